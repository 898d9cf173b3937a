"""README.md and docs/ stay true: their command lines parse with the tools' own parsers, the
paths they name exist, their links resolve, and no file of the repository narrates its
development history. Each check is also shown failing on an injected defect."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _doccheck as dc  # noqa: E402

TOOLS = dc.entry_points()
# written in pieces so that this file does not match the history check itself
HISTORY_LINE = 'measured in ro' + 'und 2, sess' + 'ion 5 (iss' + 'ue 13)'


def test_the_documented_tools_are_the_entry_points():
    assert {'ftc-sim', 'ftc-run', 'ftc-replay', 'ftc-report', 'ftc-bag', 'ftc-params'} <= set(TOOLS)


@pytest.mark.parametrize('doc', dc.documents(), ids=lambda p: p.name)
def test_every_command_line_parses(doc):
    lines = dc.command_lines(doc.read_text())
    errors = [e for e in (dc.parse_error(line, TOOLS) for line in lines) if e]
    assert not errors, errors


def test_the_readme_shows_the_main_commands():
    lines = dc.command_lines((dc.ROOT / 'README.md').read_text())
    assert any(line.startswith('ftc-sim campaign') for line in lines)
    assert any(line.startswith('ftc-run') for line in lines)


@pytest.mark.parametrize('doc', dc.documents(), ids=lambda p: p.name)
def test_every_named_path_exists_and_every_link_resolves(doc):
    text = doc.read_text()
    assert not dc.missing_paths(text), dc.missing_paths(text)
    assert not dc.broken_links(text, doc), dc.broken_links(text, doc)


def test_no_file_narrates_the_history():
    found = {str(p.relative_to(dc.ROOT)): dc.history_lines(p.read_text(errors='replace'))
             for p in dc.text_files()}
    found = {k: v for k, v in found.items() if v}
    assert not found, found


def test_the_readme_is_a_front_door():
    assert len((dc.ROOT / 'README.md').read_text().splitlines()) <= 300


def test_every_scenario_key_is_documented():
    from ftc_analysis.scenario import DEFAULTS
    text = (dc.ROOT / 'docs' / 'scenarios.md').read_text()

    def keys(d, prefix=''):
        for k, v in d.items():
            if isinstance(v, dict) and v and k not in ('gains',):
                yield from keys(v, f'{prefix}{k}.')
            else:
                yield prefix + k
    missing = [k for k in keys(DEFAULTS) if f'`{k}`' not in text]
    assert not missing, missing


# -- each check fails on what it is there to catch ------------------------------------------

def test_a_broken_command_line_is_caught():
    text = '```bash\nftc-sim SCENARIO.yaml --no-such-option 3\n```\nand `ftc-run --jobs two`\n'
    lines = dc.command_lines(text)
    assert lines == ['ftc-sim SCENARIO.yaml --no-such-option 3', 'ftc-run --jobs two']
    errors = [dc.parse_error(line, TOOLS) for line in lines]
    assert all(errors) and 'no-such-option' in errors[0] and 'two' in errors[1], errors
    assert dc.parse_error('ftc-nope --x', TOOLS).startswith('ftc-nope: no such command')
    # and a synopsis with placeholders and optional parts parses
    assert dc.parse_error('ftc-sim campaign CAMPAIGN.yaml [--out DIR] [--workers N]', TOOLS) \
        is None


def test_a_missing_path_and_a_broken_link_are_caught(tmp_path):
    text = ('see `ros_ws/src/ftc_common/ftc_common/no_such.py`, `ftc_common/qos.py` and '
            '[the benchmarks](benchmarks.md), [gone](no_such_page.md)')
    assert dc.missing_paths(text) == ['ros_ws/src/ftc_common/ftc_common/no_such.py']
    assert dc.broken_links(text, dc.ROOT / 'docs' / 'x.md') == ['no_such_page.md']


def test_a_history_line_is_caught(tmp_path):
    assert dc.history_lines(f'A figure.\n{HISTORY_LINE}\nAnother.') == [HISTORY_LINE]
    assert dc.history_lines('the main job in a round trip of 2 s') == []


def _benchmarks():
    import importlib.util
    spec = importlib.util.spec_from_file_location('benchmarks', dc.ROOT / 'scripts' /
                                                  'benchmarks.py')
    module = importlib.util.module_from_spec(spec)
    sys.modules['benchmarks'] = module  # (its dataclass looks its module up)
    spec.loader.exec_module(module)
    return module


def _benchmark_table(text: str, bm) -> str:
    return text.split(bm.BEGIN, 1)[1].split(bm.END, 1)[0].strip()


def test_the_benchmark_table_is_the_scripts_rendering():
    """docs/benchmarks.md's table is what scripts/benchmarks.py renders from
    docs/benchmarks.json (every figure with its commit, machine and date), not hand-edited;
    and every benchmark's command runs a script or tool that exists."""
    bm = _benchmarks()
    assert _benchmark_table(bm.DOC.read_text(), bm) == bm.render(bm.load())
    assert set(bm.load()) <= {b.name for b in bm.BENCHES}  # no figure of a bench gone
    for b in bm.BENCHES:
        first = b.command.split()[1] if b.command.startswith('python ') else b.command.split()[0]
        assert first in TOOLS or (dc.ROOT / first).exists(), b


def test_a_hand_edited_benchmark_figure_is_caught():
    """The check of the test above, on the doc with one figure edited by hand."""
    bm = _benchmarks()
    stored, text = bm.load(), bm.DOC.read_text()
    figure = stored[next(iter(stored))]['figure']
    assert figure in text
    edited = text.replace(figure, figure + ', faster than ever', 1)
    assert _benchmark_table(text, bm) == bm.render(stored)
    assert _benchmark_table(edited, bm) != bm.render(stored)
