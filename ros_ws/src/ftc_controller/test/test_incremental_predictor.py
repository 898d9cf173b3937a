"""The incremental predictor's compiled call on its state arrays: its room management
(growth and moving a trajectory to the front) changes nothing, and with an exact model it
predicts what the exact predictor integrates."""
from __future__ import annotations

import numpy as np
import pytest

from ftc_controller.predictor import ExactPredictor, IncrementalPredictor
from manip_model import TwoLinkArm


@pytest.mark.parametrize('history', ['recorded', 'latest'])
def test_room_management_is_invisible_and_the_prediction_is_the_exact_one(history):
    arm, N, rng = TwoLinkArm(), np.ones((2, 1)), np.random.default_rng(3)
    small = IncrementalPredictor(arm, N, fault_history=history, capacity=4)
    large = IncrementalPredictor(arm, N, fault_history=history, capacity=8192)
    exact = ExactPredictor(arm, N, fault_history=history)
    td, period, x0, u0 = 0.2, 0.002, np.array([0.3, -0.4, 0.1, 0.2]), [0.5, -0.5]
    worst = 0.0
    for k in range(600):
        t = k * period
        t_s = max(0.0, t - td + 0.001)  # at a command's instant: a piece end of the model
        # 'recorded': the sample is the model's own state (an exact model); 'latest': the
        # estimate jumps, and the prediction re-integrates the horizon with it
        f = [2.0 + (6.0 if history == 'latest' and t > 0.6 else 0.0)]
        x_s = exact.predict(0.0, x0, u0, t_s, f) if history == 'recorded' else x0
        args = (t_s, x_s, u0, t + 0.001, f, [0.1])
        a, b, c = small.predict(*args), large.predict(*args), exact.predict(*args)
        assert np.array_equal(a, b)
        worst = max(worst, float(np.max(np.abs(a - c))))
        u = rng.normal(size=2)
        for p in (small, large, exact):
            p.record(t + 0.001, u, f)
    assert small.reanchors == large.reanchors and small.swaps == large.swaps > 0
    assert len(small._MT) > 4  # it grew
    if history == 'recorded':
        assert worst < 1e-9
