"""Which observer designs there are: the built-in ones and those other packages declare in the
entry point group DESIGN_GROUP (`NAME = module:Class` in their setup.py, a subclass of
fault_observer.plugin.PluginObserver; docs/extending.md), with each one's parameters, which
the observer's spec declares as `<design>.<name>`.

Discovery happens when this module is first imported (by fault_observer.params), not by
fault_observer.plugin, so a plugin's own module imports its base without triggering it. A
plugin that does not load, is not a PluginObserver, has a name that is not a parameter-name
prefix, or parameters that are not ftc_common.paramspec.Param is left out with its reason on
stderr: the nodes start whatever a plugin does.
"""
from __future__ import annotations

import dataclasses
import re
import sys

from ftc_common.paramspec import Param

from .plugin import PluginObserver

DESIGN_GROUP = 'fault_observer.designs'
BUILTIN_DESIGNS = ('adaptive', 'certified')
_NAME = re.compile(r'^[a-z][a-z0-9_]*$')
_PARAM = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')


def _params_of(design: str, cls: type) -> tuple[Param, ...]:
    out = []
    for p in cls.PARAMS:
        if not isinstance(p, Param) or not _PARAM.match(p.name):
            raise TypeError(f'PARAMS holds {p!r}, not a Param with a parameter name')
        out.append(dataclasses.replace(
            p, name=f'{design}.{p.name}', doc=f'{p.doc} (design {design})'))
    return tuple(out)


def discover() -> tuple[dict[str, type], tuple[Param, ...]]:
    """({name: class}, their parameters) of the designs other packages declare."""
    from importlib.metadata import entry_points
    designs, params = {}, []
    for ep in entry_points(group=DESIGN_GROUP):
        where = f'observer design {ep.name!r} ({ep.value})'
        if ep.name in BUILTIN_DESIGNS or not _NAME.match(ep.name):
            print(f'fault_observer: {where} ignored: the name must be a lower-case identifier '
                  f'other than {BUILTIN_DESIGNS}', file=sys.stderr)
            continue
        try:
            cls = ep.load()
            if not (isinstance(cls, type) and issubclass(cls, PluginObserver)):
                raise TypeError('not a subclass of fault_observer.plugin.PluginObserver')
            own = _params_of(ep.name, cls)
        except Exception as exc:  # noqa: BLE001 - a broken plugin must not stop ours
            print(f'fault_observer: {where} left out: {type(exc).__name__}: {exc}',
                  file=sys.stderr)
            continue
        designs[ep.name] = cls
        params.extend(own)
    return designs, tuple(params)


PLUGIN_DESIGNS, PLUGIN_PARAMS = discover()
DESIGNS = BUILTIN_DESIGNS + tuple(sorted(PLUGIN_DESIGNS))
