"""The predictor's command history on arrays (ftc_controller.predictor.CommandHistory): what
it keeps under records, re-issues and growth past its capacity, and the pieces the compiled
walk integrates over."""
from __future__ import annotations

import bisect

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ftc_controller.predictor import CommandHistory

# (time step [s], >= 0 moves forward; < 0: a re-issue that far back), torque
records = st.lists(st.tuples(st.floats(-0.02, 0.01), st.floats(-50.0, 50.0)),
                   min_size=1, max_size=400)


@settings(max_examples=60, deadline=None)
@given(records=records, horizon=st.floats(0.01, 0.5))
def test_the_history_keeps_what_a_list_of_the_same_records_keeps(records, horizon):
    hist = CommandHistory(horizon, capacity=8)
    t_list, u_list = [], []
    t = 0.0
    for step, value in records:
        t = max(t + (step if step != 0.0 else 1e-3), -1.0)
        tau = np.array([value, -value])
        hist.record(t, tau)
        # a re-issue replaces what is at or after its instant; then the horizon's cut
        while t_list and t <= t_list[-1]:
            t_list.pop(), u_list.pop()
        t_list.append(t), u_list.append(tau)
        cut = bisect.bisect_left(t_list, t - horizon) - 1
        if cut > 64:
            del t_list[:cut], u_list[:cut]
        assert hist.t.tolist() == t_list
        assert np.array_equal(hist.u, np.array(u_list).reshape(-1, 2))


@settings(max_examples=60, deadline=None)
@given(times=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=30, unique=True),
       t0=st.floats(-0.2, 1.0), length=st.floats(1e-4, 0.5))
def test_the_pieces_tile_the_interval_with_the_command_active_at_each(times, t0, length):
    hist = CommandHistory(5.0)
    times = sorted(times)
    for k, t in enumerate(times):
        hist.record(t, np.full(2, float(k)))
    before = np.full(2, -1.0)
    t1 = t0 + length
    pieces = list(hist.segments(t0, t1, before))
    assert pieces[0][0] == t0 and pieces[-1][1] == t1
    for (a, b, u), (a_next, _, _) in zip(pieces, pieces[1:] + [(t1, None, None)]):
        assert a < b and b == a_next
        active = bisect.bisect_right(times, a) - 1
        assert u[0] == (float(active) if active >= 0 else -1.0)
