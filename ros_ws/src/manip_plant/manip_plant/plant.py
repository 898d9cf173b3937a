"""The plant: eq. (1) with an actuator fault N f(t) and a disturbance D d(t), integrated by RK4
at a fixed physics step under a zero-order-held command. Pure: seconds, N*m, ndarrays.

A step's stage torques and its RK4 are one compiled kernel (`step_jit`, numba, cached) over
eq. (1)'s scalar functions and the fault profile as data (faults.profile_value); the
command, timeout and saturation policies stay in PlantSimulator.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit
from numba.extending import register_jitable

from manip_model import ParameterError, TwoLinkArm, as_vector
from manip_model.arm import gravity_terms
from manip_model.integrators import rk4_arm_step_scalar
from manip_model.kernels import arm_params, source_key

from . import faults
from .faults import ZERO, Profile, ZeroDisturbance, ZeroFault, profile_value

TIMEOUT_POLICIES = ('gravity_damping', 'zero_torque', 'hold_position')  # codes: the indices


@register_jitable
def timeout_torque(p, policy, x, q_hold, damping, stiffness):
    """(tau1, tau2) [N m] of the timeout policy TIMEOUT_POLICIES[policy] at the state x,
    unsaturated: gravity_damping g(q) - damping dq; zero_torque; hold_position g(q) +
    stiffness (q_hold - q) - damping dq. Plain Python for PlantSimulator, compiled for the
    reference loop (ftc_analysis.fastloop)."""
    if policy == 1:
        return 0.0, 0.0
    g1, g2 = gravity_terms(p, x[0], x[1])
    if policy == 2:
        return (g1 + stiffness * (q_hold[0] - x[0]) - damping * x[2],
                g2 + stiffness * (q_hold[1] - x[1]) - damping * x[3])
    return g1 - damping * x[2], g2 - damping * x[3]


def command_error(data, n: int = 2, limit: float = math.inf) -> str | None:
    """Why a command vector cannot be applied, or None if it can: ros2_control's rule (length,
    finite), and no magnitude beyond `limit` [N m] (an implausible command is a broken or
    hostile publisher's, to refuse, not to saturate and apply)."""
    if len(data) != n:
        return f'wrong length {len(data)} (expected {n})'
    if not all(math.isfinite(v) for v in data):
        return 'non-finite value'
    if not all(abs(v) <= limit for v in data):
        return f'beyond command_limit {limit:g} N m'
    return None


def steps_per(rate: float, physics_rate: float, name: str) -> int:
    """Physics steps per period of `rate` [Hz]; ParameterError (a ValueError) unless the
    rate divides physics_rate."""
    ratio = physics_rate / rate if rate > 0.0 else -1.0
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ParameterError(f'{name} {rate} must divide physics_rate {physics_rate}')
    return int(round(ratio))


MAX_TIMED = 64  # timed commands waiting for their instant, at most


@dataclass
class PlantCounters:
    """What the plant did that an operator should know about."""

    steps: int = 0
    commands_accepted: int = 0
    commands_rejected: int = 0
    saturated_steps: int = 0
    timeout_steps: int = 0
    # accepted commands a newer one replaced before they acted
    commands_superseded: int = 0
    # timed commands (set_command not_before) that arrived after their instant: acted at the
    # next command step, one period later than their controller predicted
    commands_late: int = 0
    last_reject_reason: str = ''


@register_jitable
def physics_step(p, x, applied, N, kind, c, extra, t, h):
    """One RK4 step of eq. (1) from t to t + h under the held torque `applied` plus the fault
    N f(s) of the profile (kind, c) (faults.profile_value) and `extra` (3, 2), the rest of
    the external torque at the stage times s = t, t + h/2, t + h: the new (q1, q2, dq1, dq2)."""
    tau = np.empty((3, 2))
    for k in range(3):
        s = t if k == 0 else (t + 0.5 * h if k == 1 else t + h)
        f = profile_value(kind, c, s)
        for i in range(2):
            nf = 0.0
            for j in range(N.shape[1]):
                nf += N[i, j] * f
            tau[k, i] = applied[i] + (nf + extra[k, i])
    return rk4_arm_step_scalar(p, x[0], x[1], x[2], x[3], tau[0, 0], tau[0, 1], tau[1, 0],
                               tau[1, 1], tau[2, 0], tau[2, 1], h)


def _build(source_key: int):
    """The cached step kernel; `source_key` only enters numba's cache key (a closure
    constant: source_key(faults))."""

    @njit(cache=True, fastmath=False)
    def step_jit(p, x, applied, N, kind, c, extra, t, h):
        """physics_step as a new (4,) array."""
        source_key  # noqa: B018  (keys the cache on the arm's and the faults' source)
        out = np.empty(4)
        out[0], out[1], out[2], out[3] = physics_step(p, x, applied, N, kind, c, extra, t, h)
        return out

    return step_jit


step_jit = _build(source_key(faults))  # the arm's equations and faults.profile_value


@dataclass
class PlantSimulator:
    """Fixed-step simulation of the faulty arm.

    t = steps * h exactly (no accumulated float drift). The command is held between updates;
    if none arrived within `command_timeout` seconds of plant time (or none ever), the
    timeout policy applies instead: 'gravity_damping' (tau = g(q) - timeout_damping * dq),
    'zero_torque', or 'hold_position' (tau = g(q) + timeout_stiffness * (q_hold - q) -
    timeout_damping * dq, q_hold where the timeout began). Applied torques saturate at
    +/- effort_limit per joint.

    `command_rate` [Hz] > 0: a command takes effect only at the physics step right after an
    instant k / command_rate (a hardware loop that reads its command buffer once per cycle);
    one accepted in between waits for that step, and a newer one replaces it. The torque then
    switches at known instants only, which is what the fault observer's input model (the
    sample's effort held from one physics step after the sample, `input_step`) and the
    lockstep round assume: commands that act whenever they happen to arrive put the switch
    anywhere in the sample interval, and the observer reads the difference as a fault
    (docs/reliability.md, "A late command"). 0: at the step after its arrival.

    A timed command (`set_command(tau, not_before=a)`, a a command instant: the controller's
    ftc_common.command_grid.act_instant of its tick) waits for the command step at a, however
    early it arrives, so it acts when the controller predicted it would; one that arrives
    after a is counted late and acts at the next command step, unless a newer one due there
    replaces it. Of several due at one step the newest (by arrival) acts; the others count as
    superseded, as do the oldest waiting ones beyond MAX_TIMED.
    """

    arm: TwoLinkArm = field(default_factory=TwoLinkArm)
    fault: Profile = field(default_factory=ZeroFault)
    disturbance: Profile = field(default_factory=ZeroDisturbance)
    N: np.ndarray = field(default_factory=lambda: np.ones((2, 1)))
    D: np.ndarray = field(default_factory=lambda: np.eye(2))
    physics_rate: float = 1000.0
    x0: np.ndarray = field(default_factory=lambda: np.zeros(4))
    effort_limit: float = 300.0
    command_limit: float = math.inf
    command_timeout: float = 0.1
    timeout_policy: str = 'gravity_damping'
    timeout_damping: float = 5.0
    timeout_stiffness: float = 100.0
    command_rate: float = 0.0
    payload_mass: float = 0.0
    payload_time: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.physics_rate) and self.physics_rate > 0.0):
            raise ParameterError(f'physics_rate must be > 0, got {self.physics_rate}')
        if not (math.isfinite(self.effort_limit) and self.effort_limit > 0.0):
            raise ParameterError(f'effort_limit must be > 0, got {self.effort_limit}')
        if not (math.isfinite(self.command_timeout) and self.command_timeout > 0.0):
            raise ParameterError(f'command_timeout must be > 0, got {self.command_timeout}')
        if self.timeout_policy not in TIMEOUT_POLICIES:
            raise ParameterError(f'timeout_policy must be one of {TIMEOUT_POLICIES}')
        if not (math.isfinite(self.timeout_damping) and self.timeout_damping >= 0.0):
            raise ParameterError('timeout_damping must be >= 0')
        if not (math.isfinite(self.timeout_stiffness) and self.timeout_stiffness >= 0.0):
            raise ParameterError('timeout_stiffness must be >= 0')
        self.N = np.ascontiguousarray(np.asarray(self.N, dtype=float).reshape(2, -1))
        self.D = np.asarray(self.D, dtype=float).reshape(2, -1)
        if self.N.shape[1] != self.fault.dim:
            raise ParameterError(f'N is 2x{self.N.shape[1]} but the fault has {self.fault.dim} '
                                 'component(s)')
        if self.D.shape[1] != self.disturbance.dim:
            raise ParameterError(f'D is 2x{self.D.shape[1]} but the disturbance has '
                                 f'{self.disturbance.dim} component(s)')
        self.h = 1.0 / self.physics_rate
        # physics steps between command instants (0: on arrival)
        self._command_period = (steps_per(self.command_rate, self.physics_rate, 'command_rate')
                                if self.command_rate != 0.0 else 0)
        self._pending: np.ndarray | None = None
        self._timed: list[tuple[float, np.ndarray]] = []  # (instant [s], tau), by arrival
        self._has_disturbance = not isinstance(self.disturbance, ZeroDisturbance)
        self._params = arm_params(self.arm)
        # a payload picked up: m2 grows by payload_mass [kg] from the step that starts at
        # payload_time [s] on (a gripper closing on a held mass)
        if not (math.isfinite(self.payload_mass) and math.isfinite(self.payload_time)
                and self.payload_time >= 0.0):
            raise ParameterError('payload_mass must be finite and payload_time finite, >= 0')
        self.loaded_arm = replace(self.arm, m2=self.arm.m2 + self.payload_mass)  # (checked)
        self._payload_step = (round(self.payload_time * self.physics_rate)
                              if self.payload_mass != 0.0 else -1)
        # the fault as data for the compiled step; another profile is evaluated here and
        # passed with the disturbance as the step's extra torque
        self._fault_data = ((self.fault.kind, np.array(self.fault.constants, dtype=float))
                            if hasattr(self.fault, 'constants') else None)
        self._no_extra = np.zeros((3, 2))
        self._zero_constants = np.zeros(1)  # ZERO's (it reads none)
        # compile (or load from numba's cache) now, not in the first paced step
        step_jit(self._params, np.zeros(4), np.zeros(2), self.N, ZERO, self._zero_constants,
                 self._no_extra, 0.0, self.h)
        self.x = as_vector(self.x0, 4, 'x0').copy()
        self.counters = PlantCounters()
        self._command = np.zeros(2)
        self._command_time: float | None = None
        self.applied = np.zeros(2)
        self.in_timeout = True
        self.q_hold = self.x[:2].copy()  # hold_position: where the timeout found the arm
        # (onset, last command before it) [s of plant time] of each timeout after a command
        self.timeout_episodes: list[tuple[float, float]] = []

    @property
    def t(self) -> float:
        """Plant time [s] of the current state."""
        return self.counters.steps * self.h

    @property
    def command_period(self) -> int:
        """Physics steps between command instants (command_rate); 0 = on arrival."""
        return self._command_period

    def _on_command_step(self) -> bool:
        """Whether the next step may take a new command (command_rate)."""
        period = self._command_period
        return period <= 1 or self.counters.steps % period == 1

    def reject_command(self, reason: str) -> str:
        """Count a command that is not applied, and keep why; returns `reason`."""
        self.counters.commands_rejected += 1
        self.counters.last_reject_reason = reason
        return reason

    def set_command(self, tau, not_before: float | None = None) -> str | None:
        """Hold `tau` [N m] from the next step on (command_rate > 0: from the next command
        step; with `not_before` [s of plant time], a command instant: from the command step
        at that instant, or the next one if it has passed); returns the reason it was
        rejected, or None."""
        reason = command_error(tau, limit=self.command_limit)
        if reason is None and not_before is not None and not (
                self._command_period and math.isfinite(not_before)):
            reason = ('a timed command needs command_rate > 0 and a finite instant, got '
                      f'{not_before!r}')
        if reason is not None:
            return self.reject_command(reason)
        self.counters.commands_accepted += 1
        if not_before is not None:
            if not_before < self.t - 0.5 * self.h:
                self.counters.commands_late += 1
            self._timed.append((not_before, np.array(tau, dtype=float)))
            if len(self._timed) > MAX_TIMED:  # (instants far ahead: the caller's stamp bound)
                del self._timed[0]
                self.counters.commands_superseded += 1
            if self._on_command_step():
                self._take_due()
            return None
        if self._pending is not None or self._command_time == self.t:
            self.counters.commands_superseded += 1  # one that had not acted yet is replaced
        self._pending = np.array(tau, dtype=float)
        if self._on_command_step():
            self._take_pending()
        return None

    def _take_pending(self) -> None:
        self._command, self._pending = self._pending, None
        self._command_time = self.t

    def _take_due(self) -> None:
        """At a command step: the newest timed command due by now acts; older due ones are
        superseded (only one acts per step); later ones wait."""
        now = self.t + 0.5 * self.h
        due = [i for i, (instant, _) in enumerate(self._timed) if instant <= now]
        if not due:
            return
        if self._command_time == self.t:  # one acted at this step already
            self.counters.commands_superseded += 1
        self.counters.commands_superseded += len(due) - 1
        self._command = self._timed[due[-1]][1]
        self._command_time = self.t
        self._timed = [e for e in self._timed if e[0] > now]

    def fault_torque(self, t: float) -> np.ndarray:
        """N f(t) [N m per joint]."""
        return self.N @ self.fault(t)

    def disturbance_torque(self, t: float) -> np.ndarray:
        """D d(t) [N m per joint]."""
        return self.D @ self.disturbance(t)

    def external_torque(self, t: float) -> np.ndarray:
        """N f(t) + D d(t) [N m per joint]; skips the disturbance when there is none."""
        tau = self.N @ self.fault(t)
        if self._has_disturbance:
            tau = tau + self.D @ self.disturbance(t)
        return tau

    def _is_stale(self) -> bool:
        return (self._command_time is None
                or self.t - self._command_time > self.command_timeout + 1e-12)

    def held_torque(self) -> np.ndarray:
        """The torque [N m] the next step() applies: the held command, or the timeout policy,
        saturated. (What the plant reports as the effort of the sample at self.t.)"""
        if not self._is_stale():
            tau = self._command
        else:
            policy = TIMEOUT_POLICIES.index(self.timeout_policy)
            tau = np.array(timeout_torque(self._params, policy, self.x, self.q_hold,
                                          self.timeout_damping, self.timeout_stiffness))
        return np.clip(tau, -self.effort_limit, self.effort_limit)

    def step(self) -> np.ndarray:
        """Advance one physics step; returns the applied (saturated, fault-free) torque."""
        was = self.in_timeout
        self.in_timeout = self._is_stale()
        if self.in_timeout:
            self.counters.timeout_steps += 1
            if not was:
                self.q_hold = self.x[:2].copy()
                if self._command_time is not None and len(self.timeout_episodes) < 1000:
                    self.timeout_episodes.append((self.t, self._command_time))
        applied = self.held_torque()
        if not self.in_timeout and np.any(applied != self._command):
            self.counters.saturated_steps += 1
        t, h = self.t, self.h
        if self.counters.steps == self._payload_step:
            self.arm, self._params = self.loaded_arm, arm_params(self.loaded_arm)
        # Fault and disturbance vary within the step: evaluated at the RK4 stage times
        if self._fault_data is not None:
            kind, c = self._fault_data
            extra = (np.array([self.D @ self.disturbance(s) for s in (t, t + 0.5 * h, t + h)])
                     if self._has_disturbance else self._no_extra)
        else:
            kind, c = ZERO, self._zero_constants
            extra = np.array([self.external_torque(s) for s in (t, t + 0.5 * h, t + h)])
        self.x = step_jit(self._params, self.x, applied, self.N, kind, c, extra, t, h)
        self.applied = applied
        self.counters.steps += 1
        if self._pending is not None and self._on_command_step():
            self._take_pending()  # now, so that held_torque() says what the next step applies
        if self._timed and self._on_command_step():
            self._take_due()
        return applied

