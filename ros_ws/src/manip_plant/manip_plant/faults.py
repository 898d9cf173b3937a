"""Actuator fault profiles f(t) of section 5.1 and bounded disturbances d(t). Pure, seconds in.

Each profile is a callable t -> ndarray of shape (p,) (fault, N*m through N) or (n,)
(disturbance, N*m through D). Defaults are the paper's numbers. The fault profiles are also
data, (`kind`, `constants`), for `profile_value`, the one formula of each that both their
calls and the plant's compiled step evaluate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np
from numba.extending import register_jitable

from manip_model import ParameterError

CASE3_FORMS = ('printed', 'triangle')

# the fault profiles of section 5.1 as data for profile_value: (kind, constants)
ZERO, CONSTANT, SINE, RAMP = 0, 1, 2, 3


@register_jitable
def profile_value(kind, c, t):
    """f(t) of the section 5.1 profile `kind` with its constants c (`constants` of the
    classes below), t [s]: the one implementation, called by the classes and compiled into the
    plant's step (manip_plant.plant).

    Each piece is closed on the left and open on the right, so that a value sampled at an
    instant is the one that acts after it: a fault that ends at t_off is 0 there, as in the
    plant's step from t_off on. (Closed on the right, the controller's true-fault sample at
    the end of case 3 said -18 N m for a control period the plant was already without it,
    and its predictor carried that over the delay: 1.9x the RMS of td = 0 at td = 0.5 s.)"""
    if kind == CONSTANT:  # c = (magnitude, t_on, t_off)
        return c[0] if c[1] <= t < c[2] else 0.0
    if kind == SINE:  # c = (amplitude, omega, t_on, t_off)
        return c[0] * math.sin(c[1] * t) if c[2] <= t < c[3] else 0.0
    if kind == RAMP:  # c = (slope, t_on, t_peak, t_off, level at t_on on the falling side)
        if c[1] <= t < c[2]:
            return c[0] * (t - c[1])
        if c[2] <= t < c[3]:
            return c[4] - c[0] * (t - c[1])
    return 0.0


class Profile(Protocol):
    """A signal of time: t [s] -> value, shape (dim,)."""

    dim: int

    def __call__(self, t: float) -> np.ndarray: ...


@dataclass(frozen=True)
class ZeroFault:
    """No fault: f(t) = 0."""

    dim: int = 1
    kind: ClassVar[int] = ZERO

    @property
    def constants(self) -> tuple[float, ...]:
        return (0.0,)

    def __call__(self, t: float) -> np.ndarray:
        return np.zeros(self.dim)


@dataclass(frozen=True)
class ConstantFault:
    """Case 1: f = magnitude on [t_on, t_off), else 0."""

    magnitude: float = 13.5
    t_on: float = 30.0
    t_off: float = 60.0
    dim: int = 1
    kind: ClassVar[int] = CONSTANT

    @property
    def constants(self) -> tuple[float, ...]:
        return (self.magnitude, self.t_on, self.t_off)

    def __call__(self, t: float) -> np.ndarray:
        return np.full(self.dim, profile_value(self.kind, self.constants, t))


@dataclass(frozen=True)
class SineFault:
    """Case 2: f = amplitude sin(omega t) on [t_on, t_off), else 0."""

    amplitude: float = 13.5
    omega: float = 0.5
    t_on: float = 25.0
    t_off: float = 75.0
    dim: int = 1
    kind: ClassVar[int] = SINE

    @property
    def constants(self) -> tuple[float, ...]:
        return (self.amplitude, self.omega, self.t_on, self.t_off)

    def __call__(self, t: float) -> np.ndarray:
        return np.full(self.dim, profile_value(self.kind, self.constants, t))


@dataclass(frozen=True)
class RampFault:
    """Case 3, the fast time-varying fault.

    f = slope (t - t_on) on [t_on, t_peak); on [t_peak, t_off) either the printed
    24 - slope (t - t_on) (`form='printed'`: jumps from 21 to 3 at t = 50, ends at -18) or the
    continuous triangle 2 slope (t_peak - t_on) - slope (t - t_on) = 42 - 0.7 (t - 20)
    (`form='triangle'`); 0 elsewhere.
    """

    slope: float = 0.7
    t_on: float = 20.0
    t_peak: float = 50.0
    t_off: float = 80.0
    form: str = 'printed'
    printed_offset: float = 24.0
    dim: int = 1
    kind: ClassVar[int] = RAMP

    def __post_init__(self) -> None:
        if self.form not in CASE3_FORMS:
            raise ParameterError(f'case 3 form must be one of {CASE3_FORMS}, got {self.form!r}')
        if not self.t_on <= self.t_peak <= self.t_off:
            raise ParameterError('case 3 needs t_on <= t_peak <= t_off')

    @property
    def constants(self) -> tuple[float, ...]:
        top = (self.printed_offset if self.form == 'printed'
               else 2.0 * self.slope * (self.t_peak - self.t_on))
        return (self.slope, self.t_on, self.t_peak, self.t_off, top)

    def __call__(self, t: float) -> np.ndarray:
        return np.full(self.dim, profile_value(self.kind, self.constants, t))


def fault_case(case: int, case3_form: str = 'printed', scale: float = 1.0,
               time_shift: float = 0.0) -> Profile:
    """The fault of case 0 (none), 1 (constant), 2 (slow sine) or 3 (fast ramp) of section 5.1.

    `scale` multiplies the magnitude; `time_shift` [s] moves the onset and end (not the
    sine's phase reference).
    """
    if not math.isfinite(scale) or not math.isfinite(time_shift):
        raise ParameterError('fault scale and time_shift must be finite')
    if case == 0:
        return ZeroFault()
    if case == 1:
        return ConstantFault(magnitude=13.5 * scale, t_on=30.0 + time_shift,
                             t_off=60.0 + time_shift)
    if case == 2:
        return SineFault(amplitude=13.5 * scale, t_on=25.0 + time_shift, t_off=75.0 + time_shift)
    if case == 3:
        return RampFault(slope=0.7 * scale, printed_offset=24.0 * scale, t_on=20.0 + time_shift,
                         t_peak=50.0 + time_shift, t_off=80.0 + time_shift, form=case3_form)
    raise ParameterError(f'fault case must be 0, 1, 2 or 3, got {case}')


@dataclass(frozen=True)
class ZeroDisturbance:
    """d(t) = 0 (the default)."""

    dim: int = 2

    def __call__(self, t: float) -> np.ndarray:
        return np.zeros(self.dim)


@dataclass(frozen=True)
class BoundedDisturbance:
    """d_i(t) = (bound / sqrt(n)) sin(omega_i t + phi_i), so ||d(t)||_2 <= bound at all t.

    omega [rad/s] per component; phases phi_i drawn uniformly from [0, 2 pi) with `seed`.
    """

    bound: float
    omega: tuple[float, ...] = (1.3, 2.1)
    seed: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.bound) and self.bound >= 0.0):
            raise ParameterError(f'disturbance bound must be finite and >= 0, got {self.bound}')
        rng = np.random.default_rng(self.seed)
        object.__setattr__(self, '_phase', rng.uniform(0.0, 2.0 * math.pi, len(self.omega)))

    @property
    def dim(self) -> int:
        return len(self.omega)

    def __call__(self, t: float) -> np.ndarray:
        w = np.asarray(self.omega)
        return self.bound / math.sqrt(self.dim) * np.sin(w * t + self._phase)
