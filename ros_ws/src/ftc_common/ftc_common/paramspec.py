"""One parameter spec per component: default, range, choices, unit, doc, read-only, once.

ROS-free (like generate_parameter_library's YAML, as a frozen dataclass). From a `Spec` come:
the node's declarations and validation (ftc_common.params.declare_spec), the installed
`config/*.yaml` (`Spec.config_yaml`), the parameter tables of docs/parameters.md (`Spec.markdown_table`,
checked by a test), and the defaults the scenario mapping starts from (`Spec.defaults`).

A parameter is either read-only or live: a live one names the runtime attribute that a change
sets (`live`), so that accepting a new value always has an effect.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

Check = Callable[[Any], 'str | None']


class ParamError(ValueError):
    """A parameter value that the spec refuses, with the reason."""


@dataclass(frozen=True)
class Param:
    name: str
    default: Any
    doc: str
    unit: str = ''
    min: float | int | None = None
    max: float | int | None = None
    choices: tuple = ()
    read_only: bool = True
    check: Check | None = None   # extra rule: returns the reason a value is refused, or None
    live: str = ''               # for a live parameter: the runtime attribute it sets

    def __post_init__(self) -> None:
        if not self.read_only and not self.live:
            raise ValueError(f'{self.name}: a parameter that can change must say what it sets')
        if (self.min is None) != (self.max is None):
            raise ValueError(f'{self.name}: give both bounds or none')
        reason = self.validate(self.default)
        if reason:
            raise ValueError(f'{self.name}: default refused: {reason}')

    def validate(self, value) -> str | None:
        """The reason `value` is refused, or None. Types are ROS's: a float parameter takes a
        float, an int one an int, a list one a list of the same element type."""
        d = self.default
        if isinstance(d, bool):
            if not isinstance(value, bool):
                return f'{self.name} must be a bool, got {value!r}'
        elif isinstance(d, int):
            if isinstance(value, bool) or not isinstance(value, int):
                return f'{self.name} must be an integer, got {value!r}'
        elif isinstance(d, float):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f'{self.name} must be a number, got {value!r}'
            if not math.isfinite(value):
                return f'{self.name} must be finite, got {value!r}'
        elif isinstance(d, str):
            if not isinstance(value, str):
                return f'{self.name} must be a string, got {value!r}'
        elif isinstance(d, (list, tuple)):
            if not isinstance(value, (list, tuple)):
                return f'{self.name} must be a list, got {value!r}'
            if d and isinstance(d[0], float) and not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                    for v in value):
                return f'{self.name} must be finite numbers, got {list(value)}'
        if self.min is not None and not (self.min <= value <= self.max):
            return f'{self.name} must be in [{self.min:g}, {self.max:g}], got {value!r}'
        if self.choices and value not in self.choices:
            return f'{self.name} must be one of {self.choices}, got {value!r}'
        if self.check is not None:
            reason = self.check(value)
            return f'{self.name}: {reason}' if reason else None
        return None

    def default_text(self) -> str:
        d = self.default
        if isinstance(d, bool):
            return 'true' if d else 'false'
        if isinstance(d, str):
            return f'`{d}`' if d else "`''`"
        if isinstance(d, (list, tuple)):
            return '[' + ', '.join(_num(v) for v in d) + ']'
        return _num(d)

    def meaning_text(self) -> str:
        parts = [self.doc + (f' [{self.unit}]' if self.unit else '')]
        if self.choices:
            parts.append('one of ' + ', '.join(f'`{c}`' for c in self.choices))
        if self.min is not None:
            parts.append(f'range [{_num(self.min)}, {_num(self.max)}]')
        parts.append('read-only' if self.read_only else 'live')
        return '; '.join(parts)


def _num(v) -> str:
    if isinstance(v, str):
        return repr(v)
    if isinstance(v, float):
        if v.is_integer() and abs(v) < 1e6:
            return f'{v:.1f}'
        return f'{v:g}' if abs(v) < 1e6 else f'{v:.0e}'
    return str(v)


def of_length(length: int, minimum: float | None = None) -> Check:
    """`length` values, each finite and >= `minimum` if one is given."""
    def check(value) -> str | None:
        if len(value) != length:
            return f'need {length} values, got {len(value)}'
        if minimum is not None and not all(math.isfinite(v) and v >= minimum for v in value):
            return f'need finite values >= {minimum:g}, got {list(value)}'
        return None
    return check


@dataclass(frozen=True)
class Spec:
    """The parameters of one node (`node` is its default name)."""

    node: str
    params: tuple[Param, ...]
    doc: str = ''

    def __post_init__(self) -> None:
        names = [p.name for p in self.params]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f'{self.node}: parameters declared twice: {sorted(dup)}')

    def __iter__(self):
        return iter(self.params)

    def __getitem__(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)

    def __contains__(self, name: str) -> bool:
        return any(p.name == name for p in self.params)

    def defaults(self) -> dict[str, Any]:
        return {p.name: _copy(p.default) for p in self.params}

    def resolve(self, overrides: dict | None = None) -> dict[str, Any]:
        """The defaults with `overrides` applied and every value checked (ParamError)."""
        values = self.defaults()
        for name, value in (overrides or {}).items():
            if name not in self:
                raise ParamError(f'{self.node}: unknown parameter {name!r}')
            reason = self[name].validate(value)
            if reason:
                raise ParamError(reason)
            values[name] = value
        return values

    def config_yaml(self, header: str = '') -> str:
        """The installed config/<node>.yaml: every parameter at its default."""
        lines = [f'# {line}'.rstrip() for line in header.splitlines()] if header else []
        lines += [f'{self.node}:', '  ros__parameters:']
        for p in self.params:
            lines.append(f'    {p.name}: {_yaml(p.default)}')
        return '\n'.join(lines) + '\n'

    def markdown_table(self) -> str:
        rows = ['| name | default | meaning |', '|---|---|---|']
        for p in self.params:
            rows.append(f'| `{p.name}` | {p.default_text()} | {_md(p.meaning_text())} |')
        return '\n'.join(rows)


def _md(text: str) -> str:
    return text.replace('|', '\\|')


def _copy(v):
    return list(v) if isinstance(v, (list, tuple)) else v


def _yaml(v) -> str:
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return "''" if v == '' else (v if v.replace('_', '').replace('/', '').replace('.', '')
                                     .replace('-', '').isalnum() and not v[0].isdigit()
                                     else repr(v))
    if isinstance(v, (list, tuple)):
        return '[' + ', '.join(_yaml(e) for e in v) + ']'
    return str(v)
