"""Which control laws there are: the built-in ones (ftc_controller.laws) and those other
packages declare in the entry point group LAW_GROUP (`NAME = module:Class` in their
setup.py, a subclass of laws.PluginLaw; docs/extending.md), with every law's gains and their
defaults, from which the controller's parameter spec declares `<law>.<gain>`.

Discovery (ftc_common.plugins.load_plugins) happens when this module is first imported (by
ftc_controller.params, the scenario checks, make_law), not by ftc_controller.laws, so a
plugin's own module imports the laws without triggering it. A plugin that does not load, is
not a PluginLaw, has a name that is not a parameter-name prefix, gains that are not one
value or one per joint, or a compiled_torque that cannot be compiled
(laws.compiled_torque_problem) is left out with its reason on stderr: the nodes start
whatever a plugin does.
"""
from __future__ import annotations


import numpy as np

from ftc_common.plugins import PARAM_NAME, load_plugins

from .laws import BUILTIN_LAWS, PAPER_GAINS, PluginLaw, compiled_torque_problem

LAW_GROUP = 'ftc_controller.laws'


def _gain_defaults(cls: type) -> dict[str, list[float]]:
    """{gain: [value per joint]} of a plugin's GAINS (a number, or one per joint)."""
    problem = compiled_torque_problem(cls)
    if problem is not None:
        raise ValueError(problem)
    out = {}
    for name, value in cls.GAINS.items():
        if not PARAM_NAME.match(str(name)):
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
    found = load_plugins(LAW_GROUP, 'ftc_controller', 'law', BUILTIN_LAWS, PluginLaw,
                         lambda _, cls: _gain_defaults(cls))
    return ({name: cls for name, (cls, _) in found.items()},
            {name: gains for name, (_, gains) in found.items()})


PLUGIN_LAWS, _PLUGIN_GAINS = discover()
CONTROLLERS = BUILTIN_LAWS + tuple(sorted(PLUGIN_LAWS))
LAW_GAINS = {**PAPER_GAINS, **_PLUGIN_GAINS}
