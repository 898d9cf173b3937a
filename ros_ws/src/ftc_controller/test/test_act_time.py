"""When a tick's command acts (DelayCompensatedLaw.act_time): on the control grid exactly
t + latency (the lockstep round and the reference loop, bit for bit); off it, the first
command instant of the plant's grid that a command leaving `transit` later can still make."""
from __future__ import annotations

import math

from hypothesis import given, strategies as st

from ftc_controller.loop import DelayCompensatedLaw

T, L = 0.005, 0.001


def _loop(transit: float, period: float = T) -> DelayCompensatedLaw:
    return DelayCompensatedLaw(None, None, None, L, True, period=period, transit=transit)


@given(st.integers(0, 100_000))
def test_a_tick_on_the_grid_acts_latency_later_exactly(k):
    t = k * 5_000_000 * 1e-9  # as the lockstep tick: integer ns to seconds
    assert _loop(0.0005).act_time(t) == t + L


@given(st.floats(0.0, 500.0), st.floats(0.0, 0.02))
def test_an_off_grid_tick_acts_at_the_first_instant_it_can_make(t, transit):
    loop = _loop(transit)
    k = round(t / T)
    if abs(t - k * T) <= 1e-9:
        return
    a = loop.act_time(t)
    n = (a - L) / T
    assert abs(n - round(n)) < 1e-6               # a command instant of the grid
    assert a >= t + transit - 1e-9                # the command can be there by then
    assert a - T < t + transit + 1e-9             # and no earlier instant could be made


def test_examples_of_late_ticks():
    loop = _loop(0.0005)
    assert math.isclose(loop.act_time(10.0003), 10.001)   # in time for this cycle's step
    assert math.isclose(loop.act_time(10.0007), 10.006)   # too late for it: the next one
    assert math.isclose(loop.act_time(10.0032), 10.006)
    assert _loop(0.0005, period=0.0).act_time(10.0032) == 10.0032 + L  # no grid


def test_a_transit_beyond_the_latency_misses_even_the_own_instant():
    # on the grid but slower than the plant's offset: the next cycle's step, continuously
    for t in (10.0, 10.0 + 1e-12, 10.0 + 2e-9, 10.0001):
        assert math.isclose(_loop(0.002).act_time(t), 10.006)
