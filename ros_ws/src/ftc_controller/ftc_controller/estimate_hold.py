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

When estimates come back, the held value stays (still carried) until the live one comes within
`takeover_tolerance` of it, or for `takeover_wait` at most (a restarted observer starts from
f_hat = 0 and converges), and then the compensated value moves from the held one to the live
one along a smoothstep over `takeover_time`: a restarted observer takes over without a step in
the command, and without its unconverged first estimates being compensated.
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
                 takeover_time: float, takeover_tolerance: float = math.inf,
                 takeover_wait: float = 0.0) -> None:
        self.carry_bound = carry_bound      # [units of f]
        self.hold_time = hold_time          # [s]
        self.decay_time = decay_time        # [s]
        self.takeover_time = takeover_time  # [s]
        self.takeover_tolerance = takeover_tolerance  # [units of f]
        self.takeover_wait = takeover_wait  # [s]
        self.held: np.ndarray | None = None  # the value compensated while stale
        self._last = None                    # (f_last, t_last, rate) it is carried from
        self._back = math.nan                # when estimates came back [s]
        self._since = math.nan               # when the take-over began [s]
        self._from: np.ndarray | None = None

    def stale(self, t: float, f_last: np.ndarray, t_last: float,
              rate: np.ndarray | None) -> np.ndarray:
        """The value to compensate at sample time t [s] for an estimate last heard at
        t_last."""
        self._last = (np.array(f_last, dtype=float), t_last, rate)
        self._back = self._since = math.nan
        self.held = self._carried(t)
        return self.held

    def _carried(self, t: float) -> np.ndarray:
        f_last, t_last, rate = self._last
        age = max(t - t_last, 0.0)
        f = f_last
        if rate is not None:
            f = f + np.clip(np.asarray(rate, float) * min(age, self.hold_time),
                            -self.carry_bound, self.carry_bound)
        if age > self.hold_time:
            f = f * math.exp(-(age - self.hold_time) / self.decay_time)
        return f

    def live(self, t: float, f: np.ndarray) -> tuple[np.ndarray, bool]:
        """The value to compensate for the live estimate f at sample time t [s], and whether
        a take-over from a held value is under way (the slope then is not extrapolated)."""
        if self.held is None:
            return f, False
        f = np.asarray(f, float)
        if math.isnan(self._since):
            if math.isnan(self._back):
                self._back = t
            held = self._carried(t)
            if np.max(np.abs(f - held)) > self.takeover_tolerance and \
                    t - self._back < self.takeover_wait:
                return held, True  # not yet: the live estimate is still converging
            self._since, self._from = t, held
        w = smoothstep((t - self._since) / self.takeover_time) if self.takeover_time > 0 else 1.0
        if w >= 1.0:
            self.held = self._from = self._last = None
            self._since = self._back = math.nan
            return f, False
        return self._from + w * (f - self._from), True
