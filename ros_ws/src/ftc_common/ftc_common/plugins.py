"""What other packages add by Python entry point (their setup.py's `entry_points`, `NAME =
module:Class`): the one discovery both registries run, the control laws'
(ftc_controller.registry) and the observer designs' (fault_observer.registry). Pure.

A plugin whose name is not a lower-case identifier (a parameter-name prefix) or is one of the
built-in names is ignored; one that does not load, is not a subclass of the base, or whose
description raises is left out; a name two packages claim for different classes is left out
for both (which one a scenario meant cannot be told: one must be renamed). Each is said on
stderr, one line with the reason: the nodes start whatever a plugin does.
"""
from __future__ import annotations

import re
import sys
from typing import Callable, Iterable

NAME = re.compile(r'^[a-z][a-z0-9_]*$')  # a plugin's name: a parameter-name prefix
PARAM_NAME = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')  # a name of a plugin's own parameter


def load_plugins(group: str, owner: str, kind: str, builtin: tuple[str, ...], base: type,
                 describe: Callable[[str, type], object],
                 found: Iterable | None = None) -> dict[str, tuple[type, object]]:
    """{name: (class, describe(name, class))} of the entry points in `group` (or of `found`,
    entry points as importlib.metadata gives them), in their order; owner and kind name the
    registry and what it holds in the lines on stderr (e.g. 'ftc_controller', 'law')."""
    if found is None:
        from importlib.metadata import entry_points
        found = entry_points(group=group)
    found = list(found)
    claims: dict[str, list[str]] = {}
    for ep in found:  # (one package on two paths lists the same value twice: not a clash)
        if ep.value not in claims.setdefault(ep.name, []):
            claims[ep.name].append(ep.value)
    out: dict[str, tuple[type, object]] = {}
    for ep in found:
        where = f'{kind} {ep.name!r} ({ep.value})'
        if ep.name in out:
            continue
        if len(claims[ep.name]) > 1:
            if ep.value == claims[ep.name][0]:
                print(f"{owner}: {kind} {ep.name!r} left out: claimed by "
                      f"{' and by '.join(claims[ep.name])}; rename one", file=sys.stderr)
            continue
        if ep.name in builtin or not NAME.match(ep.name):
            print(f'{owner}: {where} ignored: the name must be a lower-case identifier other '
                  f'than {builtin}', file=sys.stderr)
            continue
        try:
            cls = ep.load()
            if not (isinstance(cls, type) and issubclass(cls, base)):
                raise TypeError(f'not a subclass of {base.__module__}.{base.__qualname__}')
            description = describe(ep.name, cls)
        except Exception as exc:  # noqa: BLE001 - a broken plugin must not stop ours
            print(f'{owner}: {where} left out: {type(exc).__name__}: {exc}', file=sys.stderr)
            continue
        out[ep.name] = (cls, description)
    return out
