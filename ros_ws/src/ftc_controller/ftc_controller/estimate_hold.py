"""What the law compensates while the fault estimate is stale (a dead or stalled observer), and
how a returning estimate takes over. ROS-free; times are the samples' stamps [s].

While stale (stale_estimate_policy 'hold'), the last estimate f_last of stamp t_last is carried
by the slope it had (the controller's FaultRateEstimator), the carried change bounded by
`carry_bound`:

    f_held(t) = f_last + clip(rate * (t - t_last), -carry_bound, carry_bound)

and once it is older than `hold_time`, it decays towards zero with the time constant
`decay_time` (an estimate that old is a guess, and compensating a guess forever is not safe).
A fault persists: compensating nothing at once is the worst choice while one is present
(PDSMC lost 6.1 rad to case 3's ramp with its observer killed).

When estimates come back, the compensated value moves from the held one to the live one along
a smoothstep over `takeover_time`, so that a restarted observer (from f_hat = 0, converging)
takes over without a step in the command.
"""
from __future__ import annotations

import math

import numpy as np


def smoothstep(s: float) -> float:
    """0 at s <= 0, 1 at s >= 1, with zero slope at both ends: 3 s^2 - 2 s^3."""
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


class EstimateHold:
    def __init__(self, carry_bound: float, hold_time: float, decay_time: float,
                 takeover_time: float) -> None:
        self.carry_bound = carry_bound      # [units of f]
        self.hold_time = hold_time          # [s]
        self.decay_time = decay_time        # [s]
        self.takeover_time = takeover_time  # [s]
        self.held: np.ndarray | None = None  # the value compensated while stale
        self._since = math.nan               # when the take-over began [s]
        self._from: np.ndarray | None = None

    def stale(self, t: float, f_last: np.ndarray, t_last: float,
              rate: np.ndarray | None) -> np.ndarray:
        """The value to compensate at sample time t [s] for an estimate last heard at
        t_last."""
        age = max(t - t_last, 0.0)
        f = np.array(f_last, dtype=float)
        if rate is not None:
            step = np.clip(np.asarray(rate, float) * min(age, self.hold_time),
                           -self.carry_bound, self.carry_bound)
            f = f + step
        if age > self.hold_time:
            f = f * math.exp(-(age - self.hold_time) / self.decay_time)
        self.held = f
        self._since = math.nan
        return f

    def live(self, t: float, f: np.ndarray) -> tuple[np.ndarray, bool]:
        """The value to compensate for the live estimate f at sample time t [s], and whether
        a take-over from a held value is under way (the slope then is not extrapolated)."""
        if self.held is None:
            return f, False
        if math.isnan(self._since):
            self._since, self._from = t, self.held
        w = smoothstep((t - self._since) / self.takeover_time) if self.takeover_time > 0 else 1.0
        if w >= 1.0:
            self.held = self._from = None
            self._since = math.nan
            return f, False
        return self._from + w * (np.asarray(f, float) - self._from), True
