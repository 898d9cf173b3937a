"""Which control laws there are: the built-in ones (ftc_controller.laws) and those other
packages declare in the entry point group LAW_GROUP (`NAME = module:Class` in their
setup.py, a subclass of laws.PluginLaw; docs/extending.md), with every law's gains and their
defaults, from which the controller's parameter spec declares `<law>.<gain>`.

Discovery happens when this module is first imported (by ftc_controller.params, the
scenario checks, make_law), not by ftc_controller.laws, so a plugin's own module imports the
laws without triggering it. A plugin that does not load, is not a PluginLaw, has a name that
is not a parameter-name prefix, or gains that are not one value or one per joint is left
out with its reason on stderr: the nodes start whatever a plugin does.
"""
from __future__ import annotations

import re
import sys

import numpy as np

from .laws import BUILTIN_LAWS, PAPER_GAINS, PluginLaw

LAW_GROUP = 'ftc_controller.laws'
_NAME = re.compile(r'^[a-z][a-z0-9_]*$')  # a law's name: a parameter-name prefix
_GAIN = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')


def _gain_defaults(cls: type) -> dict[str, list[float]]:
    """{gain: [value per joint]} of a plugin's GAINS (a number, or one per joint)."""
    out = {}
    for name, value in cls.GAINS.items():
        if not _GAIN.match(str(name)):
            raise ValueError(f'gain name {name!r} is not a parameter name')
        v = np.asarray(value, dtype=float).reshape(-1)
        if v.size == 1:
            v = np.repeat(v, 2)
        if v.shape != (2,) or not np.all(np.isfinite(v)):
            raise ValueError(f'gain {name}: need a finite number or one per joint (2), '
                             f'got {value!r}')
        out[str(name)] = [float(x) for x in v]
    return out


def discover() -> tuple[dict[str, type], dict[str, dict[str, list[float]]]]:
    """({name: class}, {name: gain defaults}) of the laws other packages declare."""
    from importlib.metadata import entry_points
    laws, gains = {}, {}
    for ep in entry_points(group=LAW_GROUP):
        where = f'law {ep.name!r} ({ep.value})'
        if ep.name in BUILTIN_LAWS or not _NAME.match(ep.name):
            print(f'ftc_controller: {where} ignored: the name must be a lower-case identifier '
                  f'other than {BUILTIN_LAWS}', file=sys.stderr)
            continue
        try:
            cls = ep.load()
            if not (isinstance(cls, type) and issubclass(cls, PluginLaw)):
                raise TypeError('not a subclass of ftc_controller.laws.PluginLaw')
            defaults = _gain_defaults(cls)
        except Exception as exc:  # noqa: BLE001 - a broken plugin must not stop ours
            print(f'ftc_controller: {where} left out: {type(exc).__name__}: {exc}',
                  file=sys.stderr)
            continue
        laws[ep.name], gains[ep.name] = cls, defaults
    return laws, gains


PLUGIN_LAWS, _PLUGIN_GAINS = discover()
CONTROLLERS = BUILTIN_LAWS + tuple(sorted(PLUGIN_LAWS))
LAW_GAINS = {**PAPER_GAINS, **_PLUGIN_GAINS}
