"""The plant's clock modes (manip_plant.clock_modes): how many steps are due when, by mode."""
from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from manip_plant.clock_modes import ClockMode

MS = 1_000_000  # [ns]


def test_lockstep_needs_sim_time_as_fast_as_possible():
    for sim_time, rtf in ((False, 0.0), (True, 1.0)):
        with pytest.raises(ValueError, match='lockstep needs'):
            ClockMode(sim_time, rtf, True, 1000.0)
    assert ClockMode(True, 0.0, True, 1000.0).describe() == 'sim time, lockstep'


@settings(max_examples=200, deadline=None)
@given(rtf=st.floats(0.01, 100.0), start_ms=st.integers(0, 10**6),
       elapsed_ms=st.integers(0, 10**5))
def test_paced_sim_time_takes_rtf_times_the_elapsed_steps(rtf, start_ms, elapsed_ms):
    mode = ClockMode(True, rtf, False, 1000.0)
    mode.start(start_ms * MS)
    due = mode.steps_due((start_ms + elapsed_ms) * MS, 0, 10)
    # the step that starts at the current plant time is due too
    x = elapsed_ms * rtf  # plant ms = steps elapsed
    assert due - 1 <= x + 1e-6 and x < due + 1e-6
    assert mode.timer_period() == pytest.approx(1e-3 / rtf)


def test_wall_clock_is_real_speed_and_refuses_a_real_time_factor():
    mode = ClockMode(False, 1.0, False, 500.0)
    mode.start(0)
    assert mode.steps_due(1000 * MS, 0, 5) == 501  # 1 s of 2 ms steps, and the next one
    assert mode.timer_period() == pytest.approx(0.002)
    assert 'sim_time mode only' in mode.refusal(2.0)


def test_a_new_real_time_factor_paces_from_where_the_plant_is():
    mode = ClockMode(True, 1.0, False, 1000.0)
    mode.start(0)
    assert mode.steps_due(2000 * MS, 0, 1) == 2001
    assert mode.refusal(4.0) is None and 'cannot switch' in mode.refusal(0.0)
    mode.set_real_time_factor(4.0, 2000 * MS, 2000)
    # no jump at the change; four times the steps per second after it
    assert mode.steps_due(2000 * MS, 2000, 1) == 2001
    assert mode.steps_due(3000 * MS, 2000, 1) == 6001


def test_as_fast_as_possible_is_one_sample_period_a_callback():
    mode = ClockMode(True, 0.0, False, 1000.0)
    assert mode.timer_period() == 0.0
    assert mode.steps_due(123 * MS, 40, 5) == 45
    assert 'cannot switch' in mode.refusal(1.0)
