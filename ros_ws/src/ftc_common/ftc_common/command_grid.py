"""The command grid: when a command of a control tick acts. Pure; seconds.

A plant with a command rate takes commands at the physics step right after each instant
k * period (manip_plant.plant, `command_rate`): the command instants are k * period + offset,
offset one physics step. The controller predicts its state to the instant its command will act
(ftc_controller.loop.DelayCompensatedLaw.act_time) and, with timed commands, the plant applies
each stamped command at that same instant (manip_plant.plant.PlantSimulator.set_command,
`not_before`): both call act_instant, so prediction and plant cannot disagree on it.
"""
from __future__ import annotations

import math

#: [s] the default of how long a command takes from its tick to the plant (controller and
#: plant command_transit); below one physics step, so that ticks on the grid act at t + step
COMMAND_TRANSIT = 0.0005
#: [s] the transit `ftc-run --wall-clock` gives timed commands (scenario plant.timed_commands):
#: a tick's command reaches the plant after the tick's compute and one DDS hop, whose p99
#: here is a few ms (bench/graph.py prints both); a later command acts a period late
WALL_CLOCK_TRANSIT = 0.003
#: [periods] how far past a command instant a time still counts as at it (float rounding)
GRID_EPS = 1e-9


def act_instant(t: float, period: float, offset: float, transit: float) -> float:
    """The command instant [s] a command of a tick at t [s] acts at: the first k * period +
    offset at or after t + transit (transit: how long the command takes to reach the plant).
    Without a grid (period 0): t + offset. A tick on the grid with transit <= offset acts at
    t + offset exactly (returned as such, so that lockstep and the reference loop, whose ticks
    are on the grid, stay bit-identical)."""
    if period <= 0.0:
        return t + offset
    k = round(t / period)
    if abs(t - k * period) <= 1e-9 and transit <= offset:
        return t + offset
    # within GRID_EPS of an instant is at it: t + transit - offset in floats lands a few ulps
    # past an exact multiple of the period (0.044 + 0.003 - 0.001 = 0.046000000000000006),
    # and a bare ceil would act a whole period late
    return math.ceil((t + transit - offset) / period - GRID_EPS) * period + offset
