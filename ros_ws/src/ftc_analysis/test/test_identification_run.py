"""The identification (manip_model.identification) on what the loop measures of the real arm:
ftc-sim's run of the paper's trajectory (PDSMC, td = 0, no fault) on an arm 20 % lighter at
link 1 and 30 % heavier at link 2 than the model, with joint friction, quantized encoders and
noisy velocities; the identifier reads the sensors' /joint_states and the applied torque."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate
from manip_model import TwoLinkArm
from manip_model.identification import Identifier, base_parameters

pytestmark = pytest.mark.slow  # (conftest.py) two runs identified sample by sample

TRUE = TwoLinkArm(m1=0.8, m2=1.3, viscous=(0.5, 0.5), coulomb=(1.0, 1.0))
SCENARIO = {
    'name': 'identification', 'duration': 14.0,
    'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
    'network': {'delay': 0.0}, 'fault_estimate': 'oracle',
    'plant': {'fault_case': 0, 'arm': {'m1': 0.8, 'm2': 1.3},
              'friction': {'viscous': [0.5, 0.5], 'coulomb': [1.0, 1.0]},
              'sensors': {'position_resolution': 2 * math.pi / 2 ** 16,
                          'velocity_noise': 0.01}},
}


def _identify(duration: float, N) -> tuple[np.ndarray, np.ndarray, Identifier]:
    run = simulate(from_dict({**SCENARIO, 'duration': duration}))
    measured = run.extras['measured']
    ident = Identifier(base_parameters(TwoLinkArm()), N=N, input_step=1e-3)
    theta = []
    for k in range(len(run.t)):
        ident.update(run.t[k], measured[k, :2], measured[k, 2:], run.u[k])
        theta.append(ident.theta)
    return run.t, np.array(theta), ident


def test_the_base_parameters_within_2_percent_in_10_s_with_no_fault_to_separate():
    """The fault known to be absent (N = 0: no fault column): measured 0.32 % at 10 s,
    0.33 % at 29 s; the model (the start) is 30 % off in a2, a3, a5."""
    t, theta, ident = _identify(14.0, np.zeros((2, 1)))
    truth = base_parameters(TRUE)
    late = t >= 10.0
    rel = np.abs(theta[late, :5] - truth[:5]) / truth[:5]
    assert rel.max() < 0.02, rel.max(axis=0)
    # friction (0.5 N m s/rad, 1 N m): within 0.2 of each (measured: 0.02-0.11)
    assert np.all(np.abs(theta[late, 5:] - truth[5:]) < 0.2), theta[-1, 5:]
    assert ident.excited


def test_beside_an_unknown_fault_one_parameter_stays_off():
    """With the fault estimated beside theta (N = [1, 1]): a1, a3, a4, a5 within 4.2 % from
    10 s on (0.7 % at 29 s), but a2 = m2 l2^2 stays 11-14 % off (10.7 % at 10 s, 13.4 % at 29 s): on the paper's
    trajectory the filtered fault column and a2's are nearly aligned. The open problem of
    separating the arm from the fault; f (no fault here) stays within 0.3 N m of 0."""
    t, theta, ident = _identify(30.0, np.ones((2, 1)))
    truth = base_parameters(TRUE)
    rel = np.abs(theta[:, :5] - truth[:5]) / truth[:5]
    late = t >= 10.0
    assert rel[late][:, [0, 2, 3, 4]].max() < 0.05, rel[-1]
    assert 0.05 < rel[late, 1].max() < 0.2, rel[-1]   # the defect, measured
    assert abs(ident.fault[0]) < 0.3, ident.fault


@pytest.mark.xfail(strict=True, reason='theta still moves 6 % after the gate closes: the '
                   'freeze after motion is not right yet (a 1 s window, threshold 1000)')
def test_an_arm_that_stops_after_moving_is_frozen():
    """Learnt while the arm moves, then the arm held still (its last measured position, noisy
    velocities, the torque that holds it): once the window's information has decayed theta
    is frozen, where it was, while the fault estimate still follows."""
    t, theta, ident = _identify(12.0, np.zeros((2, 1)))
    assert ident.excited
    q = np.array([0.4, -0.3])
    u = TRUE.gravity(q)
    rng = np.random.default_rng(5)
    frozen_at, held = None, []
    for k in range(200 * 40):
        ident.update(t[-1] + (k + 1) * 5e-3, q, 0.01 * rng.standard_normal(2), u)
        if not ident.excited and frozen_at is None:
            frozen_at = k * 5e-3
        held.append(ident.theta)
    held = np.array(held)
    assert frozen_at is not None and frozen_at < 20.0, frozen_at  # a few windows of 5 s
    after = held[int((frozen_at + 1.0) / 5e-3):]
    drift = np.max(np.abs(after - after[0]) / np.maximum(np.abs(after[0]), 0.1))
    assert drift < 1e-6, drift
