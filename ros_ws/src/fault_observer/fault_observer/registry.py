"""Which observer designs there are: the built-in ones and those other packages declare in the
entry point group DESIGN_GROUP (`NAME = module:Class` in their setup.py, a subclass of
fault_observer.plugin.PluginObserver; docs/extending.md), with each one's parameters, which
the observer's spec declares as `<design>.<name>`.

Discovery (ftc_common.plugins.load_plugins) happens when this module is first imported (by
fault_observer.params), not by fault_observer.plugin, so a plugin's own module imports its
base without triggering it. A plugin that does not load, is not a PluginObserver, has a name
that is not a parameter-name prefix, or parameters that are not ftc_common.paramspec.Param is
left out with its reason on stderr: the nodes start whatever a plugin does.
"""
from __future__ import annotations

import dataclasses

from ftc_common.paramspec import Param
from ftc_common.plugins import PARAM_NAME, load_plugins

from .plugin import PluginObserver

DESIGN_GROUP = 'fault_observer.designs'
BUILTIN_DESIGNS = ('adaptive', 'certified')


def _params_of(design: str, cls: type) -> tuple[Param, ...]:
    out = []
    for p in cls.PARAMS:
        if not isinstance(p, Param) or not PARAM_NAME.match(p.name):
            raise TypeError(f'PARAMS holds {p!r}, not a Param with a parameter name')
        out.append(dataclasses.replace(
            p, name=f'{design}.{p.name}', doc=f'{p.doc} (design {design})'))
    return tuple(out)


def discover() -> tuple[dict[str, type], tuple[Param, ...]]:
    """({name: class}, their parameters) of the designs other packages declare."""
    found = load_plugins(DESIGN_GROUP, 'fault_observer', 'observer design', BUILTIN_DESIGNS,
                         PluginObserver, _params_of)
    return ({name: cls for name, (cls, _) in found.items()},
            tuple(p for _, own in found.values() for p in own))


PLUGIN_DESIGNS, PLUGIN_PARAMS = discover()
DESIGNS = BUILTIN_DESIGNS + tuple(sorted(PLUGIN_DESIGNS))
