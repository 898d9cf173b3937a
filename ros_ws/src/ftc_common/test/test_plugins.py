"""The plugins' discovery both registries run (ftc_common.plugins.load_plugins), on entry
points made here: the good one kept with its description, each kind of bad one left out or
ignored with one line on stderr that names it and says why, and nothing raised."""
from __future__ import annotations

from importlib.metadata import EntryPoint

from ftc_common.plugins import load_plugins


class Base:
    pass


class Good(Base):
    GAINS = {'k': 2.0}


class Broken(Base):
    GAINS = None  # its description raises


def _describe(name, cls):
    return {k: v * 2 for k, v in cls.GAINS.items()}


def _ep(name: str, value: str) -> EntryPoint:
    return EntryPoint(name, value, 'test.group')


def _load(eps):
    return load_plugins('test.group', 'owner', 'law', ('builtin',), Base, _describe, eps)


def test_a_good_plugin_is_kept_with_its_description(capsys):
    found = _load([_ep('good', f'{__name__}:Good')])
    assert found == {'good': (Good, {'k': 4.0})}
    assert capsys.readouterr().err == ''


def test_bad_plugins_are_left_out_with_one_line_each(capsys):
    eps = [_ep('builtin', f'{__name__}:Good'), _ep('Bad-Name', f'{__name__}:Good'),
           _ep('missing', 'no_such_module_here:Thing'), _ep('notsub', 'collections:OrderedDict'),
           _ep('broken', f'{__name__}:Broken'), _ep('good', f'{__name__}:Good')]
    found = _load(eps)
    assert list(found) == ['good']
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 5, lines
    for line, (name, words) in zip(lines, (
            ('builtin', 'ignored: the name must be'), ('Bad-Name', 'ignored: the name must be'),
            ('missing', 'left out: ModuleNotFoundError'),
            ('notsub', f'left out: TypeError: not a subclass of {__name__}.Base'),
            ('broken', 'left out: AttributeError'))):
        assert line.startswith(f"owner: law '{name}' (") and words in line, line


def test_a_name_claimed_twice_is_left_out_for_both_with_one_line(capsys):
    eps = [_ep('twice', f'{__name__}:Good'), _ep('good', f'{__name__}:Good'),
           _ep('twice', f'{__name__}:Broken'), _ep('good', f'{__name__}:Good')]
    found = _load(eps)
    # the same value twice (one package seen on two paths) is one plugin, loaded once
    assert found == {'good': (Good, {'k': 4.0})}
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == [f"owner: law 'twice' left out: claimed by {__name__}:Good and by "
                     f"{__name__}:Broken; rename one"], lines
