"""When each command acted, against when the controller predicted it would (its act time).

A wall-clock command that misses the instant its prediction was made for acts one command
period later (or never, superseded), and the predictor then integrated the wrong torque
history: the loop's error grows with the share of such commands, whatever the delay
compensation. This reads it off a run's bag, ROS-free:

- the plant's sample at s reports the torque its step from s applies (`effort`, DESIGN.md
  section 1), so a command acting from instant a shows first in the first sample at or after
  a;
- the command's tick time t is its stamp, its predicted act time `act_time(t)` (the
  controller's own, ftc_controller.loop.DelayCompensatedLaw.act_time, passed in).

Commands are matched to samples by their torque values, exactly (the float64s travel
unchanged); a torque two commands share (a saturated or held value) is ambiguous and not
counted.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass
class CommandTiming:
    commands: int        # commands with a torque (ticks that sent one)
    matched: int         # of those, unambiguous and seen in a sample
    on_time: int         # acted at the instant predicted
    late: int            # acted later (missed its instant)
    early: int           # acted before the instant predicted
    never: int           # unambiguous but never seen in a sample (superseded, or run end)
    late_by_s: np.ndarray   # how much later than predicted, per late command [s]

    @property
    def on_time_share(self) -> float:
        return self.on_time / self.matched if self.matched else float('nan')

    def row(self) -> str:
        return (f'{self.commands} commands, {self.matched} matched: {self.on_time} on time, '
                f'{self.late} late, {self.early} early, {self.never} never acted')


def command_timing(cmd_stamp, cmd_effort, sample_stamp, sample_effort,
                   act_time: Callable[[float], float]) -> CommandTiming:
    """cmd_*: the stamped commands (tick times [s], torques [N m], rows of NaN = no
    command); sample_*: the plant's samples (stamps [s] on the same clock, in order, and the
    torques they report); act_time(t): the predicted act time of a tick at t [s]."""
    cmd_stamp = np.asarray(cmd_stamp, float)
    cmd_effort = np.asarray(cmd_effort, float)
    sample_stamp = np.asarray(sample_stamp, float)
    sample_effort = np.asarray(sample_effort, float)
    sent = np.all(np.isfinite(cmd_effort), axis=1)
    keys = [tuple(u) for u in cmd_effort[sent]]
    counts = Counter(keys)
    first_seen: dict[tuple, int] = {}
    for i, u in enumerate(sample_effort):
        first_seen.setdefault(tuple(u), i)
    on_time = late = early = never = 0
    late_by = []
    for t, k in zip(cmd_stamp[sent], keys):
        # (1 us: wall-clock stamps are ROS times made plant times, good to a few 0.1 us)
        predicted = int(np.searchsorted(sample_stamp, act_time(float(t)) - 1e-6))
        if counts[k] > 1 or predicted >= len(sample_stamp):
            continue  # ambiguous, or predicted to act after the last sample
        seen = first_seen.get(k)
        if seen is None:
            never += 1
        elif seen == predicted:
            on_time += 1
        elif seen > predicted:
            late += 1
            late_by.append(sample_stamp[seen] - sample_stamp[predicted])
        else:
            early += 1
    matched = on_time + late + early
    return CommandTiming(int(sent.sum()), matched, on_time, late, early, never,
                         np.asarray(late_by))
