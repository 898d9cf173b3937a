"""One control tick on the delayed sample: the state the law acts on (the sample itself, or
its prediction to when the command acts), the desired sample of that reading, the law, and
the command history the predictor needs. Pure; shared by controller_node and ftc-sim."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ftc_common.command_grid import act_instant
from manip_model import SinusoidalTrajectory


@dataclass
class ControlTick:
    u: np.ndarray        # command [N m]
    x_law: np.ndarray    # the state the law acted on (sample or prediction)
    t_act: float         # when the command acts [s]
    horizon: float       # from the sample's time to the time the law's state refers to [s]


@dataclass
class DelayCompensatedLaw:
    """`use_predictor` False is the printed scheme, eq. (20): q_des(t) against q(t - td)."""

    law: object
    predictor: object
    trajectory: SinusoidalTrajectory
    latency: float
    use_predictor: bool
    effort_limit: float = float('inf')  # [N m] the plant's saturation, applied here too
    period: float = 0.0   # [s] the control grid the plant takes commands on; 0 = none
    transit: float = 0.0  # [s] from a tick until its command is at the plant
    tick_period: float = 0.0  # [s] between ticks (1 / control rate): a command's piece

    def act_time(self, t: float) -> float:
        """When the command of a tick at t [s] acts (ftc_common.command_grid.act_instant).
        Without a grid (period 0), and on the control grid (lockstep, the reference loop):
        t + latency. Off it (a wall-clock tick, late by its wake-up): the first command
        instant k period + latency that the command, `transit` after t, can still make,
        since the plant takes commands at those instants only."""
        return act_instant(t, self.period, self.latency, self.transit)

    def command(self, t: float, t_sample: float, x_sample, u_sample, f_hat,
                f_rate=None, f_time=None) -> ControlTick:
        """The command for a tick at time t [s]; raises the predictor's HorizonError when the
        sample is too far from t to predict from (then nothing is recorded).

        f_rate: the slope [1/s] of an f_hat that refers to the sample's time (the observer's);
        with the predictor, the estimate is then carried to when the command acts."""
        t_act = self.act_time(t)
        carry = f_rate is not None and f_time is not None

        def carried(when, f0=f_hat):
            """The tick's f_hat carried by its slope from its stamp to `when` [s]."""
            return np.asarray(f0, float) + np.asarray(f_rate, float) * (when - f_time)
        # the fault a 'recorded' history (the oracle's) holds on a piece: the one known now,
        # carried to the piece's middle, its mean on a ramp (at the piece's start instead:
        # 1.10x / 1.33x the RMS of td = 0 at td = 0.5 s on case 3); else the law's f_hat
        f_record = None
        if self.use_predictor:
            # the piece from this tick to its command (fault_from)
            self.predictor.fault_from(t, carried(0.5 * (t + t_act)) if carry else f_hat)
            if carry:
                # the command's piece: to the next tick, which splits it (fault_from), or to
                # the next command where that tick falls before this one acts
                end = t + self.tick_period
                f_record = carried(0.5 * (t_act + (end if end > t_act else
                                                   t_act + self.tick_period)))
            x_law = self.predictor.predict(t_sample, x_sample, u_sample, t_act, f_hat, f_rate)
            desired, horizon = self.trajectory.sample(t_act), t_act - t_sample
            if f_rate is not None:
                f_hat = np.asarray(f_hat, float) + np.asarray(f_rate, float) * (
                    horizon if f_time is None else t_act - f_time)
        else:
            x_law = x_sample
            desired, horizon = self.trajectory.sample(t), t - t_sample
            if carry and t > f_time:
                f_hat = carried(t)
        u = self.law.torque_unchecked(x_law[:2], x_law[2:], desired, f_hat)
        if not np.all(np.abs(u) <= self.effort_limit):
            # what the plant will apply: the predictor must integrate that, not the demand
            u = np.clip(u, -self.effort_limit, self.effort_limit)
        self.predictor.record(t_act, u, f_hat if f_record is None else f_record)
        return ControlTick(u, x_law, t_act, horizon)
