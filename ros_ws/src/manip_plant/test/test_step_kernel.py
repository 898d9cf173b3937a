"""The plant's compiled step (manip_plant.plant.step_jit): a fault given as data (kind,
constants) steps the arm exactly as the same fault evaluated by its class and passed as
torque, and the compiled profile_value is the classes' formula."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from manip_model import TwoLinkArm
from manip_model.kernels import arm_params
from manip_plant.faults import ZERO, fault_case
from manip_plant.plant import step_jit

P = arm_params(TwoLinkArm())
N = np.ones((2, 1))
profiles = st.sampled_from([fault_case(1), fault_case(2), fault_case(3),
                            fault_case(3, 'triangle'), fault_case(3, scale=-1.5,
                                                                  time_shift=-7.0)])


@settings(max_examples=80, deadline=None)
@given(fault=profiles, t=st.floats(0.0, 100.0), q=st.floats(-2.0, 2.0),
       u=st.floats(-40.0, 40.0))
def test_a_fault_as_data_steps_the_arm_as_the_fault_evaluated_outside(fault, t, q, u):
    h = 1e-3
    x, applied = np.array([q, -q, 0.3, -0.2]), np.array([u, 0.5 * u])
    stages = (t, t + 0.5 * h, t + h)
    outside = np.array([N @ fault(s) for s in stages])
    as_data = step_jit(P, x, applied, N, fault.kind, np.array(fault.constants), np.zeros((3, 2)),
                       t, h)
    evaluated = step_jit(P, x, applied, N, ZERO, np.zeros(1), outside, t, h)
    assert np.array_equal(as_data, evaluated)
    # and the fault acts: without it the step is another one (unless it is 0 at every stage)
    free = step_jit(P, x, applied, N, ZERO, np.zeros(1), np.zeros((3, 2)), t, h)
    if not np.any(outside):
        assert np.array_equal(as_data, free)
    elif np.max(np.abs(outside)) > 1e-6:
        assert not np.array_equal(as_data, free)
