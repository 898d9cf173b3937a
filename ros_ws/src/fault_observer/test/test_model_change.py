"""The step test (fault_observer.model_change) on an arm simulated here: an actuator fault
step and a payload step, each on noisy velocities, told apart and sized from the samples
after the step alone; the payload direction against the base parameters' own derivative."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fault_observer.model_change import (StepSettings, StepTest, as_record, diagnosis_record,
                                         diagnosis_values, payload_direction)
from manip_model import ParameterError, SinusoidalTrajectory, TwoLinkArm
from manip_model.identification import base_parameters
from manip_model.integrators import rk4_arm_step

H, SAMPLE = 0.001, 5      # physics step [s]; a sample (and a command) every 5 steps: 200 Hz
N = np.ones((2, 1))
ARM = TwoLinkArm()
STEP_AT = 2.0             # [s]
KP, KD = np.array([400.0, 250.0]), np.array([40.0, 30.0])


def _run(step: str, size: float, seed: int, noise: float = 0.01, until: float = 3.3,
         arm: TwoLinkArm = ARM):
    """Samples (t, q, dq as measured, u) of the arm under a PD + gravity law on the paper's
    trajectory (the model: `arm` before the step), with a fault step N size [N m] or a payload
    step size [kg] on m2 at STEP_AT. As the plant does: a sample's effort is the torque
    applied when it is taken, and the command computed from it acts one physics step later."""
    rng = np.random.default_rng(seed)
    traj = SinusoidalTrajectory()
    x = np.concatenate(traj.sample(0.0)[:2])
    true_arm, u, pending, out = arm, np.zeros(2), None, []
    for k in range(int(round(until / H)) + 1):
        t = k * H
        if step == 'model' and k == int(round(STEP_AT / H)):
            true_arm = replace(arm, m2=arm.m2 + size)
        if pending is not None:
            u, pending = pending, None
        if k % SAMPLE == 0:
            q_des, dq_des, _ = traj.sample(t)
            dq_meas = x[2:] + noise * rng.standard_normal(2)
            out.append((t, x[:2].copy(), dq_meas, u.copy()))
            pending = arm.gravity(x[:2]) + KP * (q_des - x[:2]) + KD * (dq_des - x[2:])
        tau = u + (N[:, 0] * size if step == 'fault' and t >= STEP_AT - 1e-12 else 0.0)
        x = rk4_arm_step(true_arm, x, tau, tau, tau, H)
    return out


def _test(samples, settings_=None, arm: TwoLinkArm = ARM, f0: float = 0.0):
    """The test from the first sample after the step, with the model before it (and the
    fault estimate f0 [N m] then); returns (diagnosis, test)."""
    start = next(i for i, s in enumerate(samples) if s[0] > STEP_AT)
    t, q, dq, u = samples[start]
    test = StepTest(t, q, dq, u, base_parameters(arm), [f0], N, (arm.l1, arm.l2), arm.g,
                    arm.coulomb_velocity, H, settings_)
    for t, q, dq, u in samples[start + 1:]:
        d = test.update(t, q, dq, u)
        if test.done:
            return d, test
    return None, test


def test_the_payload_direction_is_the_base_parameters_derivative_in_m2():
    eps = 1e-6
    numeric = (base_parameters(replace(ARM, m2=ARM.m2 + eps))
               - base_parameters(replace(ARM, m2=ARM.m2 - eps))) / (2 * eps)
    assert np.allclose(payload_direction(ARM.l1, ARM.l2), numeric, atol=1e-8)


@settings(max_examples=8, deadline=None, derandomize=True)
@given(size=st.sampled_from([-18.0, -4.0, 2.0, 3.0, 18.0]), seed=st.integers(0, 2 ** 16))
def test_an_actuator_step_is_a_fault_of_its_size(size, seed):
    d, _ = _test(_run('fault', size, seed))
    assert d is not None and d.kind == 'fault', d
    assert abs(d.size[0] - size) <= 0.005 * abs(size) + 0.05, d  # (measured: 0.011 N m)
    assert d.rss_ratio > 5 * StepSettings().ratio, d  # a payload explains little (0.998-1)


@settings(max_examples=8, deadline=None, derandomize=True)
@given(size=st.sampled_from([-0.3, 0.1, 0.2, 0.5, 1.0]), seed=st.integers(0, 2 ** 16))
def test_a_payload_step_is_a_model_change_of_its_mass(size, seed):
    d, _ = _test(_run('model', size, seed))
    assert d is not None and d.kind == 'model', d
    assert d.rss_ratio <= 0.5 * StepSettings().ratio, d  # (measured: at most 0.016)
    # within a few of its own std of the true mass (measured: 0.001 kg, std 0.0006)
    assert 0.0 < d.meta['size_std'] < 0.005 and abs(d.size[0] - size) <= 5 * d.meta['size_std'], d


@pytest.mark.parametrize('absorbed', [-1.5, 1.0])
def test_a_payload_partly_taken_as_fault_before_the_test_is_still_its_mass(absorbed):
    # the estimate the test starts from had taken `absorbed` N m of the step as a fault (the
    # identification's gate fires a few samples after it): the fit beside the payload
    # gives it back
    d, _ = _test(_run('model', 0.5, 6), f0=absorbed)
    assert d is not None and d.kind == 'model', d
    assert abs(d.size[0] - 0.5) <= 0.025, d
    assert abs(d.meta['fault_step'][0] + absorbed) <= 0.1, d


def test_noise_alone_is_no_step():
    d, test = _test(_run('fault', 0.0, 3))
    assert d is None and 'below min_torque' in test.undecided


def test_a_gap_ends_the_test_undecided():
    samples = _run('fault', 18.0, 4)
    start = next(i for i, s in enumerate(samples) if s[0] > STEP_AT)
    kept = samples[:start + 20] + samples[start + 40:]  # 0.1 s of samples lost
    d, test = _test(kept)
    assert d is None and test.undecided.startswith('a gap')


def test_the_diagnosis_reads_back_from_its_status_values():
    d, _ = _test(_run('model', 0.5, 5))
    r = diagnosis_record(diagnosis_values(d))
    assert r == as_record(d)
    assert r['kind'] == 'model' and r['size'] == [float(d.size[0])]  # to the bit
    assert r['onset'] == d.onset and r['decided'] == d.decided
    with pytest.raises(ValueError, match='not a step diagnosis'):
        diagnosis_record({**diagnosis_values(d), 'kind': 'payload'})
    with pytest.raises(ValueError, match='not a step diagnosis'):
        diagnosis_record({k: v for k, v in diagnosis_values(d).items() if k != 'size'})


@pytest.mark.parametrize('name', ['window', 'ratio', 'min_torque', 'max_gap'])
@pytest.mark.parametrize('value', [0.0, -1.0, math.nan, math.inf])
def test_bad_settings_are_refused_with_the_name(name, value):
    with pytest.raises(ParameterError, match=name):
        StepSettings(**{name: value})
