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
    """The fault known to be absent (N = 0: no fault column): measured 0.6 % at 10 s; the
    model (the start) is 30 % off in a2, a3, a5."""
    t, theta, ident = _identify(14.0, np.zeros((2, 1)))
    truth = base_parameters(TRUE)
    late = t >= 10.0
    rel = np.abs(theta[late, :5] - truth[:5]) / truth[:5]
    assert rel.max() < 0.02, rel.max(axis=0)
    # friction (0.5 N m s/rad, 1 N m): within 0.2 of each (measured: 0.02-0.11)
    assert np.all(np.abs(theta[late, 5:] - truth[5:]) < 0.2), theta[-1, 5:]
    assert ident.excited


def test_beside_an_unknown_fault_the_parameters_take_longer():
    """With the fault estimated beside theta (N = [1, 1]), the two share what the early
    motion says (a constant fault and the filtered gravity terms look alike until the arm
    has swung): measured 46 % at 10 s, 17 % at 14 s, 5 % at 20 s, 3.1 % at 29 s, and f
    (no fault here) within 0.4 N m of 0 throughout the last 10 s."""
    t, theta, ident = _identify(30.0, np.ones((2, 1)))
    truth = base_parameters(TRUE)
    rel = np.abs(theta[:, :5] - truth[:5]) / truth[:5]
    assert rel[t >= 25.0].max() < 0.05, rel[-1]
    assert rel[t >= 25.0].max() < rel[(t > 9.0) & (t < 11.0)].max()  # still converging
    assert abs(ident.fault[0]) < 0.3, ident.fault
