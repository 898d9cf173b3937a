"""The model metrics of a run (ftc_analysis.metrics.model_metrics) and the true arm a
scenario's plant runs (ftc_analysis.scenario.true_theta, payload included)."""
from __future__ import annotations

import numpy as np
import pytest

from ftc_analysis.metrics import model_metrics
from ftc_analysis.scenario import from_dict, model_theta, true_theta
from manip_model import TwoLinkArm
from manip_model.identification import base_parameters


def test_the_true_arm_takes_its_payload_at_its_time_and_the_model_is_the_models():
    scn = from_dict({'plant': {'arm': {'m2': 1.3}, 'payload': {'mass': 0.5, 'time': 40.0},
                               'friction': {'viscous': [0.5, 0.4], 'coulomb': [1.0, 0.9]}},
                     'model': {'arm': {'l1': 0.95}}})
    truth = true_theta(scn, [0.0, 39.99, 40.0, 90.0])
    before = base_parameters(TwoLinkArm(m2=1.3, viscous=(0.5, 0.4), coulomb=(1.0, 0.9)))
    after = base_parameters(TwoLinkArm(m2=1.8, viscous=(0.5, 0.4), coulomb=(1.0, 0.9)))
    assert np.array_equal(truth, [before, before, after, after])
    assert np.array_equal(model_theta(scn), base_parameters(TwoLinkArm(l1=0.95)))


def test_a_model_that_converges_is_within_tolerance_from_when_it_stays_there():
    t = np.linspace(0.0, 10.0, 101)
    truth = np.tile(base_parameters(TwoLinkArm(m2=1.3, viscous=(0.5, 0.5))), (len(t), 1))
    theta = truth * (1.0 + 0.3 * np.exp(-t))[:, None]  # 30 % off, decaying
    theta[:, 5:] = truth[:, 5:] + 0.01
    theta[50, 1] *= 1.03  # one excursion at 5 s: the stay begins after it
    m = model_metrics(t, theta, truth)
    assert m['relative_error_start'] == pytest.approx(0.3)
    assert m['within_tolerance_from'] == pytest.approx(5.1)
    assert m['max_relative_error_after'] <= 0.02 and m['relative_error_end'] < 1e-4
    assert m['friction_error_end'] == pytest.approx(0.01)
    # a model that never gets there, and one that is the truth throughout
    assert model_metrics(t, truth * 1.1, truth)['within_tolerance_from'] is None
    assert model_metrics(t, truth, truth)['within_tolerance_from'] == 0.0
