"""The controller's whole behaviour, ROS-free: input hygiene, staleness, time origin,
divergence stop, lockstep readiness, and the control tick (ftc_controller.loop).

controller_node translates messages and clocks into these calls; ftc-sim calls the same ones
on its time grid. Times are float seconds, stamps int nanoseconds.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
from numba.extending import register_jitable

from ftc_common.model_arm import model_arm
from manip_model import PLAUSIBLE, ModelError, RejoinedTrajectory, SinusoidalTrajectory

from .estimate_hold import EstimateHold
from .fault_rate import FaultRateEstimator
from .laws import make_law
from .loop import ControlTick, DelayCompensatedLaw
from .params import DELAYED_FRAME_SOURCES, SPEC, law_gains
from .predictor import HorizonError, make_predictor


@register_jitable
def fault_from_torque(N_pinv, effort, f):
    """f (m,) = the least-squares solution of N f = effort (N_pinv = pinv(N), (m, 2)): the
    controller's reading of a fault torque per joint, plain Python here and compiled in the
    reference loop (ftc_analysis.fastloop)."""
    for j in range(N_pinv.shape[0]):
        f[j] = N_pinv[j, 0] * effort[0] + N_pinv[j, 1] * effort[1]
    return f


@dataclass
class ControllerCounters:
    samples: int = 0
    samples_dropped: int = 0
    ticks: int = 0
    commands: int = 0
    stale_ticks: int = 0
    horizon_rejected: int = 0
    lockstep_stalls: int = 0
    estimates_dropped: int = 0
    stale_estimate_ticks: int = 0
    takeover_ticks: int = 0     # ticks a returning estimate was blended in from a held one
    model_errors: int = 0
    models: int = 0            # learned models taken (model_source observer)
    models_dropped: int = 0
    origins_dropped: int = 0
    origin_wait_ticks: int = 0
    ticks_advanced: int = 0    # timed commands: ticks computed for the next period's instant
    ticks_covered: int = 0     # timed commands: ticks skipped, both instants had commands
    last_drop_reason: str = ''

    def __getitem__(self, name: str):
        return getattr(self, name)


@dataclass
class TickOutcome:
    """What one tick produced: a command, or None with the reason ('' = computed)."""

    u: np.ndarray | None
    reason: str = ''
    tick: ControlTick | None = None   # the law's state and when the command acts


@dataclass
class ControllerRuntime:
    """Built from a resolved parameter set (ftc_controller.params.SPEC)."""

    params: dict
    counters: ControllerCounters = field(default_factory=ControllerCounters)

    def __post_init__(self) -> None:
        p = self.params
        self.fault_source = p['fault_estimate_source']
        self.stale_timeout = p['stale_timeout']
        self.max_stamp_offset = p['max_stamp_offset']
        self.max_future_stamp = p['max_future_stamp']
        self.estimate_timeout = p['estimate_timeout']
        self.stale_estimate_policy = p['stale_estimate_policy']
        self.hold = EstimateHold(p['stale_carry_bound'], p['stale_hold_time'],
                                 p['stale_decay_time'], p['estimate_takeover_time'],
                                 p['estimate_takeover_tolerance'], p['estimate_takeover_wait'])
        self.divergence_threshold = p['divergence_threshold']
        self.origin = p['time_origin']
        self.origin_ns: int | None = None  # the announced origin, exactly (set_origin)
        self.origin_announced = False
        self.first_rx = math.nan  # when the first sample arrived [s], time_origin < 0
        try:
            arm = self.arm = model_arm(p)  # the model it holds, not the true arm
            self.N = np.reshape(p['fault_distribution'], (2, -1))
            self._N_pinv = np.linalg.pinv(self.N)  # the minimum-norm least-squares solve
            self.law = make_law(p['controller'], arm, self.N, law_gains(p), p['feedforward'],
                                p['fault_compensation'])
            trajectory = SinusoidalTrajectory(tuple(p['trajectory_amplitude']),
                                              tuple(p['trajectory_omega']))
            # an oracle knows f as it happens; the observer's estimate (and the delayed
            # oracle's) is td old on arrival
            self.delayed_frame = self.fault_source in DELAYED_FRAME_SOURCES
            self.predictor = make_predictor(
                p['predictor'], arm, self.N, h=p['predictor_step'], horizon=p['max_horizon'],
                fault_history='latest' if self.delayed_frame else 'recorded')
            self.base_trajectory = trajectory
            period = 1.0 / p['control_rate'] if p['command_grid'] else 0.0
            self.loop = DelayCompensatedLaw(self.law, self.predictor, trajectory,
                                            p['command_latency'],
                                            p['delay_compensation'] == 'predictor',
                                            p['effort_limit'], period, p['command_transit'],
                                            1.0 / p['control_rate'])
        except (ModelError, ValueError) as exc:
            raise ValueError(f'invalid controller parameter: {exc}') from exc
        if p['timed_commands'] and not p['command_grid']:
            raise ValueError('invalid controller parameter: timed_commands needs command_grid '
                             '(the instants the plant applies stamped commands at)')
        # the estimate's slope, to carry it to when the command acts (loop.command): an
        # estimate in the delayed frame across the delay, the oracle's truth across its hop
        self.rate = (FaultRateEstimator(self.N.shape[1], p['fault_rate_window'],
                                        p['fault_rate_limit'], p['fault_jump_threshold'])
                     if p['fault_extrapolation'] and self.fault_source != 'zero' else None)
        self._truth: list[tuple[int, np.ndarray]] = []  # delayed oracle: (stamp, f), in order
        self.latest = None             # (t [s], x (4,), u (2,)) of the newest sample
        self.last_stamp_ns = -1        # its stamp
        self.last_rx = None            # when it arrived [s, the node's clock]
        self.f_hat = np.zeros(self.N.shape[1])
        self.f_stamp_ns = -1
        self.learned = p['model_source'] == 'observer'
        self.model_stamp_ns = -1  # the learned model's (its sample's stamp)
        self.estimate_writer_dead = False  # the middleware says so (liveliness), node-set
        self.diverged_at = None
        self.commanding_since = None  # the tick [s] from which commands were computed
        self.horizon = float('nan')
        self.tick_cost: list[float] = []
        self.last_act = -math.inf  # the instant [s, plant time] the newest command acts at
        self.period_ns = round(1e9 / p['control_rate'])

    @classmethod
    def from_overrides(cls, **overrides) -> 'ControllerRuntime':
        return cls(SPEC.resolve(overrides))

    @property
    def trajectory(self) -> SinusoidalTrajectory:
        return self.base_trajectory

    # -- inputs -------------------------------------------------------------------------
    def on_sample(self, stamp_ns: int, x: np.ndarray, u: np.ndarray, now: float) -> str:
        """Take a delayed sample; returns '' or the reason it was dropped."""
        t = stamp_ns * 1e-9
        if not (abs(now - t) <= self.max_stamp_offset and t - now <= self.max_future_stamp):
            return self.drop(f'stamp {t:.3f} s is {t - now:+.3f} s from the clock')
        if stamp_ns < self.last_stamp_ns:
            return self.drop('stamp went backwards')
        if self.origin < 0.0:
            self.origin = t  # until the plant's announcement (set_origin)
            self.first_rx = now
        self.last_stamp_ns = stamp_ns
        self.latest = (t, x, u)
        self.last_rx = now
        self.counters.samples += 1
        if self.fault_source == 'delayed_oracle':
            self._take_truth(stamp_ns)
        return ''

    def _take_truth(self, stamp_ns: int) -> None:
        """The delayed oracle: the true fault at the sample's time (the newest at or before
        it), as an estimate in the delayed frame."""
        truth, i = self._truth, 0
        while i + 1 < len(truth) and truth[i + 1][0] <= stamp_ns:
            i += 1
        if truth and truth[i][0] <= stamp_ns:
            self._set_estimate(stamp_ns, truth[i][1])
            del truth[:i]

    def set_origin(self, t: float, now: float | None = None, t_ns: int | None = None) -> bool:
        """The plant's announced time origin [s] (time_origin < 0; `t_ns` the same in integer
        ns, for exact plant times of wall-clock ticks); True if it changed. An origin after
        the clock `now` (beyond max_future_stamp) is dropped and counted."""
        if self.params['time_origin'] >= 0.0 or (self.origin_announced and self.origin == t):
            return False
        if not math.isfinite(t) or (now is not None and t - now > self.max_future_stamp):
            self.counters.origins_dropped += 1
            return False
        self.origin, self.origin_announced, self.origin_ns = t, True, t_ns
        return True

    def drop(self, reason: str) -> str:
        self.counters.samples_dropped += 1
        self.counters.last_drop_reason = reason
        return reason

    def on_fault_torque(self, stamp_ns: int, effort, now: float | None = None) -> bool:
        """f_hat from N f per joint (the observer's estimate or the plant's truth). Dropped
        and counted: a wrong length, a non-finite or implausible value (manip_model.PLAUSIBLE),
        a stamp before the previous estimate's or ahead of the clock `now` [s] by
        more than max_future_stamp."""
        limit = PLAUSIBLE
        t = stamp_ns * 1e-9
        if len(effort) != 2 or not all(math.isfinite(v) and abs(v) <= limit for v in effort) \
                or stamp_ns < self.f_stamp_ns \
                or (now is not None and t - now > self.max_future_stamp):
            self.counters.estimates_dropped += 1
            return False
        f = fault_from_torque(self._N_pinv, effort, np.empty(self.N.shape[1]))
        if self.fault_source == 'delayed_oracle':
            self._truth.append((stamp_ns, f))
            if self.last_stamp_ns >= stamp_ns:
                self._take_truth(self.last_stamp_ns)
        else:
            self._set_estimate(stamp_ns, f)
        return True

    def on_model(self, stamp_ns: int, theta) -> bool:
        """A learned model (model_source observer): the base parameters theta of
        manip_model.identification, as of the sample stamped `stamp_ns`, for the law and the
        predictor from the next tick on. Dropped and counted: a wrong length, a non-finite
        value, a stamp before the previous model's, a theta no arm near the model's has
        (manip_model.identification.arm_near)."""
        from manip_model.identification import N_THETA, arm_near
        try:
            if len(theta) != N_THETA or stamp_ns < self.model_stamp_ns:
                raise ValueError('wrong length or stamp')
            learned = arm_near(np.asarray(theta, float), self.arm)
        except (ValueError, ModelError):
            self.counters.models_dropped += 1
            return False
        self.law.set_arm(learned)
        self.predictor.set_arm(learned)
        self.model_stamp_ns = stamp_ns
        self.counters.models += 1
        return True

    def _set_estimate(self, stamp_ns: int, f: np.ndarray) -> None:
        self.f_hat = f
        self.f_stamp_ns = stamp_ns
        if self.rate is not None:
            self.rate.update(stamp_ns * 1e-9, f)


    # -- lockstep -----------------------------------------------------------------------
    def lockstep_ready(self, tick_ns: int, released_through_ns: int | None) -> bool:
        """Whether tick `tick_ns` can be computed: the relay has said which sample is the
        newest out at that tick (`released_through_ns`; None = not yet said, < 0 = none yet),
        and that sample and its estimate are in. An oracle also needs the true fault at the
        tick (the plant publishes it with the sample)."""
        if released_through_ns is None:
            return False
        if self.fault_source == 'oracle' and self.f_stamp_ns < tick_ns:
            return False
        if released_through_ns < 0:
            return True
        if self.last_stamp_ns < released_through_ns:
            return False
        if self.learned and self.model_stamp_ns < released_through_ns:
            return False
        return not self.delayed_frame or self.f_stamp_ns >= released_through_ns

    # -- the tick -----------------------------------------------------------------------
    def tick(self, now: float, last_rx: float | None, now_ns: int | None = None) -> TickOutcome:
        """The command for a tick at ROS time `now` [s], given when the newest sample arrived
        (`last_rx`, on the same clock), or None with the reason. `now_ns`: `now` in integer
        ns; with an announced origin the tick's plant time is then exact (a float of ROS time
        near 1.7e9 s is good to 0.2 us only, and the plant computes the instant its command
        acts at from the exact stamp: ftc_common.command_grid)."""
        c = self.counters
        c.ticks += 1
        if self.diverged_at is not None:
            return TickOutcome(None, 'diverged')
        if self.latest is None or now - last_rx > self.stale_timeout:
            c.stale_ticks += 1
            self.commanding_since = None
            return TickOutcome(None, 'stale')
        if self.params['time_origin'] < 0.0 and not self.origin_announced \
                and now - self.first_rx < self.params['origin_wait']:
            c.origin_wait_ticks += 1
            return TickOutcome(None, "no command: waiting for the plant's time origin")
        c0 = time.perf_counter()
        origin = max(self.origin, 0.0)
        t = self._plant_time(now, now_ns)
        t_s, x_s, u_s = self.latest
        t_s -= origin
        if self.commanding_since is None:
            self.commanding_since = now
            self._rejoin(t_s, x_s)
        elif self.loop.trajectory is not self.base_trajectory and \
                t_s > self.loop.trajectory.t0 + self.loop.trajectory.duration:
            self.loop.trajectory = self.base_trajectory  # faded out: the base, exactly
        if self.divergence_threshold > 0.0 and \
                now - self.commanding_since >= self.params['divergence_grace']:
            error = np.max(np.abs(self.loop.trajectory.sample(t_s)[0] - x_s[:2]))
            if not error <= self.divergence_threshold:
                self.diverged_at = t_s
                return TickOutcome(None, f'diverged: tracking error {error:.3g} rad at t = '
                                         f'{t_s:.3f} s exceeds {self.divergence_threshold:g} '
                                         'rad; no more commands')
        f_hat, f_rate = self.f_hat, None if self.rate is None else self.rate.rate
        if self.estimate_stale():
            # the documented fallback (stale_estimate_policy, ftc_controller.estimate_hold):
            # the last estimate carried by its slope within a bound to the sample's time, and
            # across the delay by the loop as a live one is (the reference simulation of a
            # dead observer on case 3's ramp: 0.60 rad without that, 0.28 rad with it), or
            # none
            c.stale_estimate_ticks += 1
            if self.stale_estimate_policy == 'zero' or self.f_stamp_ns < 0:
                # (none yet, e.g. a restarted controller whose first sample came first:
                # nothing to hold, and its first estimate is taken at once)
                f_hat, f_rate = np.zeros_like(self.f_hat), None
            else:
                f_hat = self.hold.stale(self.last_stamp_ns * 1e-9, self.f_hat,
                                        self.f_stamp_ns * 1e-9, f_rate)
        elif self.hold.held is not None:
            f_hat, taking_over = self.hold.live(self.last_stamp_ns * 1e-9, self.f_hat)
            if taking_over:
                c.takeover_ticks += 1
                f_rate = None
        f_time = None  # the time f_hat refers to: the sample's (delayed frame), or its stamp
        if not self.delayed_frame and f_rate is not None:
            f_time = self._plant_time(self.f_stamp_ns * 1e-9, self.f_stamp_ns)
        try:
            tick = self.loop.command(t, t_s, x_s, u_s, f_hat, f_rate, f_time)
        except HorizonError as exc:
            c.horizon_rejected += 1
            return TickOutcome(None, f'no command: {exc}')
        except ModelError as exc:
            # e.g. a prediction that went non-finite: no command this tick, counted; the
            # node goes on (the plant's timeout policy holds the arm meanwhile)
            c.model_errors += 1
            return TickOutcome(None, f'no command: {type(exc).__name__}: {exc}')
        if not np.all(np.isfinite(tick.u)):
            c.model_errors += 1  # never publish what the plant would have to reject
            return TickOutcome(None, 'no command: the law gave a non-finite torque')
        self.horizon = tick.horizon
        self.last_act = tick.t_act
        c.commands += 1
        self.tick_cost.append(time.perf_counter() - c0)
        if len(self.tick_cost) > 4000:
            del self.tick_cost[:2000]
        return TickOutcome(tick.u, tick=tick)

    def _plant_time(self, now: float, now_ns: int | None) -> float:
        """The plant time [s] of ROS time `now` (exact from `now_ns` once the origin is
        announced in ns)."""
        if now_ns is None or self.origin_ns is None:
            return now - max(self.origin, 0.0)
        return (now_ns - self.origin_ns) * 1e-9

    def wall_tick_ns(self, now_ns: int) -> int | None:
        """The tick [ns, ROS time] a wall-clock tick at `now_ns` computes: itself; with timed
        commands, when its command instant already has a command, the next period's tick
        (its stamp then says so, and the plant applies it at that instant); None when that one
        has its command too."""
        if not self.params['timed_commands']:
            return now_ns
        for t_ns in (now_ns, now_ns + self.period_ns):
            if self.loop.act_time(self._plant_time(t_ns * 1e-9, t_ns)) > \
                    self.last_act + 0.5 * self.loop.period:
                if t_ns != now_ns:
                    self.counters.ticks_advanced += 1
                return t_ns
        self.counters.ticks_covered += 1
        return None

    def _rejoin(self, t_s: float, x_s: np.ndarray) -> None:
        """Commands (re)start from the sample (t_s, x_s): with rejoin_time, track a reference
        that starts where the arm is and fades into the trajectory."""
        T = self.params['rejoin_time']
        base = self.base_trajectory
        if T <= 0.0:
            return
        q, dq, _ = base.sample(t_s)
        self.loop.trajectory = RejoinedTrajectory(base, t_s, tuple(x_s[:2] - q),
                                                  tuple(x_s[2:] - dq), T)

    def estimate_stale(self) -> bool:
        """The estimate lags the newest sample by more than estimate_timeout (a dead or
        stalled observer), or its writer is known dead. Sources with no estimate (zero) are
        never stale."""
        if self.fault_source == 'zero' or self.last_stamp_ns < 0:
            return False
        if self.estimate_writer_dead:
            return True
        return (self.last_stamp_ns - self.f_stamp_ns) * 1e-9 > self.estimate_timeout

    def is_stale(self, now: float) -> bool:
        return self.latest is None or now - self.last_rx > self.stale_timeout

    def health(self, now: float) -> tuple[int, str, dict]:
        """(level 0 OK / 1 WARN / 2 ERROR as in diagnostic_msgs, message, values)."""
        c = self.counters
        cost = np.array(self.tick_cost[-2000:]) * 1e3
        stale = self.is_stale(now)
        stale_estimate = self.estimate_stale()
        level = 2 if self.diverged_at is not None or c.lockstep_stalls else (
            1 if stale or stale_estimate or c.samples_dropped else 0)
        message = (f'diverged at t = {self.diverged_at:.3f} s: no commands'
                   if self.diverged_at is not None else
                   f'lockstep stalled {c.lockstep_stalls} times' if c.lockstep_stalls else
                   'no delayed sample: publishing nothing (plant timeout policy holds the arm)'
                   if stale else
                   f'fault estimate stale (older than {self.estimate_timeout:g} s, or its '
                   f'writer dead): policy {self.stale_estimate_policy}' if stale_estimate else
                   'dropping bad samples' if c.samples_dropped else 'running')
        return level, message, {
            **asdict(c), 'fault_estimate_source': self.fault_source,
            'delay_compensation': self.params['delay_compensation'],
            'horizon_s': self.horizon,
            'tick_cost_ms_mean': float(cost.mean()) if cost.size else float('nan'),
            'tick_cost_ms_max': float(cost.max()) if cost.size else float('nan'),
            'predictor_reanchors': getattr(self.predictor, 'reanchors', 0),
            'model_source': self.params['model_source'],
            'diverged_at': self.diverged_at,
            'fault_rate': None if self.rate is None else self.rate.rate.tolist(),
        }
