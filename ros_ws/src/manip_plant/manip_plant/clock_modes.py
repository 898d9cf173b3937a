"""The plant's clock modes, ROS-free: how plant time advances against the clock that paces it.

- wall clock (`sim_time: false`): plant time follows the ROS clock at real speed, catching up
  after a stall;
- sim time (`sim_time: true`, `real_time_factor` > 0): the plant is the clock source and runs
  at real_time_factor x the steady clock's speed;
- as fast as possible (`sim_time: true`, `real_time_factor: 0`): one sample period of physics
  a callback, with nothing to wait for;
- lockstep (as fast as possible, and each round waits for the controller's command:
  ftc_common.lockstep).

Times are integer ns of the pacing clock; steps are physics steps of `h` seconds.
"""
from __future__ import annotations

import math


class ClockMode:
    def __init__(self, sim_time: bool, real_time_factor: float, lockstep: bool,
                 physics_rate: float) -> None:
        if lockstep and not (sim_time and real_time_factor == 0.0):
            raise ValueError('lockstep needs sim_time: true and real_time_factor: 0.0')
        self.sim_time, self.real_time_factor, self.lockstep = (sim_time, real_time_factor,
                                                               lockstep)
        self.h = 1.0 / physics_rate
        self._start_ns = 0
        self._base_steps = 0

    @property
    def as_fast_as_possible(self) -> bool:
        return self.sim_time and self.real_time_factor == 0.0

    @property
    def speed(self) -> float:
        """Plant seconds per second of the pacing clock (paced modes)."""
        return self.real_time_factor if self.sim_time else 1.0

    def timer_period(self) -> float:
        """[s of the pacing clock] between two stepping callbacks; 0: as often as the
        executor can."""
        return 0.0 if self.as_fast_as_possible else self.h / self.speed

    def start(self, now_ns: int, steps: int = 0) -> None:
        """Pace from `now_ns`, with `steps` already taken."""
        self._start_ns, self._base_steps = now_ns, steps

    def refusal(self, real_time_factor: float) -> str | None:
        """Why real_time_factor may not change to this value at run time, or None."""
        if not self.sim_time:
            return 'real_time_factor applies in sim_time mode only'
        if (real_time_factor == 0.0) != (self.real_time_factor == 0.0):
            return 'cannot switch between paced and as-fast-as-possible at run time'
        return None

    def set_real_time_factor(self, value: float, now_ns: int, steps: int) -> None:
        self.start(now_ns, steps)  # the new speed from here: no jump in plant time
        self.real_time_factor = value

    def steps_due(self, now_ns: int, steps: int, decimation: int) -> int:
        """How many physics steps should have been taken by `now_ns` (`steps` taken so far;
        as fast as possible: one sample period more). +1: the step starting at a sample time
        may be taken as soon as that time is reached."""
        if self.as_fast_as_possible:
            return steps + decimation
        elapsed = (now_ns - self._start_ns) * 1e-9
        return self._base_steps + int(math.floor(elapsed * self.speed / self.h + 1e-9)) + 1

    def describe(self) -> str:
        if self.lockstep:
            return 'sim time, lockstep'
        return f'sim time x{self.real_time_factor:g}' if self.sim_time else 'wall clock'
