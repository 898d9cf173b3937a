"""The observer on recorded closed-loop trajectories (reference loop, td = 0, oracle control):
no fault, the three fault cases of section 5.1, paper and LMI gains, bad input."""
from __future__ import annotations

import numpy as np
import pytest

from fault_observer.lmi import LMIInputs, design
from fault_observer.observer import NO_FAULT, FaultObserver, ObserverGains
from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate


@pytest.fixture(scope='module')
def runs():
    return {c: simulate(from_dict({'duration': 80.0, 'network': {'delay': 0.0},
                                   'plant': {'fault_case': c},
                                   'controller': {'delay_compensation': 'none'}}))
            for c in (0, 1, 2)}


@pytest.fixture(scope='module')
def lmi_gains():
    # The LMI's Ra is 4-18x the paper's: Gamma_a = 1000 would make forward Euler at 1 kHz
    # unstable with it, so the LMI gains run at Gamma_a = 100.
    d = design(LMIInputs.for_arm())
    return ObserverGains(L=d.L, Ra=d.Ra, gamma_a=100.0)


def _estimate(run, gains):
    obs = FaultObserver(gains=gains)
    f_hat = np.array([obs.update(t, q, u)[0] for t, q, u in zip(run.t, run.q, run.u)])
    return obs, f_hat, f_hat - run.fault_torque[:, 0]


@pytest.mark.parametrize('which', ['paper', 'lmi'])
def test_no_fault_no_estimate(runs, lmi_gains, which):
    obs, f_hat, _ = _estimate(runs[0], ObserverGains() if which == 'paper' else lmi_gains)
    assert np.max(np.abs(f_hat[runs[0].t > 2.0])) < 0.05
    assert np.max(np.abs(obs.residual)) < 1e-3 and obs.detection.first_onset is None
    assert obs.detection.status == NO_FAULT


@pytest.mark.parametrize('which,settle', [('paper', 2.0), ('lmi', 1.5)])
def test_constant_fault_within_1_percent_soon_after_onset(runs, lmi_gains, which, settle):
    # measured: within 1 % from 31.94 s (paper gains, Gamma_a 1000; 31.0 s at Gamma_a 100)
    # and 31.18 s (LMI gains, Gamma_a 100); the issue asks for 3 s (goal 1 s)
    r = runs[1]
    obs, _, err = _estimate(r, ObserverGains() if which == 'paper' else lmi_gains)
    after = r.t >= 30.0 + settle
    window = after & (r.t <= 60.0)
    assert np.max(np.abs(err[window])) < 0.135
    assert 30.0 <= obs.detection.first_onset < 30.2


# measured RMS / amplitude: 1.0 % (paper gains, Gamma_a 1000); LMI gains at Gamma_a 100: < 15 %
@pytest.mark.parametrize('which,bound', [('paper', 0.02), ('lmi', 0.15)])
def test_slow_sine_rms_error_small(runs, lmi_gains, which, bound):
    # window [30, 75] s: from 5 s after onset to the end of the fault
    r = runs[2]
    _, _, err = _estimate(r, ObserverGains() if which == 'paper' else lmi_gains)
    m = (r.t >= 30.0) & (r.t <= 75.0)
    assert np.sqrt(np.mean(err[m] ** 2)) < bound * 13.5


def test_non_finite_state_resets_instead_of_propagating():
    obs = FaultObserver()
    obs.update(0.0, [0.0, 0.0], [0.0, 0.0])
    obs.update(0.001, [0.0, 0.0], [1e308, 1e308])  # overflows the state on the next step
    obs.update(0.002, [0.0, 0.0], [0.0, 0.0])
    assert obs.resets == 1 and np.all(np.isfinite(obs.f_hat))
    with pytest.raises(ValueError):
        obs.update(0.003, [np.nan, 0.0], [0.0, 0.0])


def test_projection_bounds_the_estimate():
    obs = FaultObserver(fmax=0.5)
    for k in range(2000):
        obs.update(k * 1e-3, [0.5, 0.5], [0.0, 0.0])  # an arm that never moves under gravity
    assert np.linalg.norm(obs.f_hat) <= 0.5 + 1e-12 and obs.saturated


@pytest.mark.parametrize('substep,input_step,bounded', [
    (1e-3, 1e-3, True),    # the default: 1 ms substeps, the later effort after one step
    (5e-3, 5e-3, False)])  # one Euler step per sample with the earlier effort held
def test_200hz_observer_in_the_delayed_loop_needs_the_input_as_applied(substep, input_step,
                                                                         bounded):
    """Samples and control at 200 Hz, td = 0.5 s, PDSMC + predictor compensating with f_hat,
    case 3 (triangle), Gamma_a 1000. The plant applies a new command from the physics step
    after its tick, so over 4 of the 5 ms between samples the torque is the one the later
    sample reports; holding the earlier one is a model error that the loop turns into
    divergence. Measured: bounded, tracking RMS 0.073 / 0.056 rad, estimate RMS 0.017 N m."""
    r = simulate(from_dict({
        'duration': 60.0, 'rates': {'publish': 200.0, 'control': 200.0},
        'plant': {'fault_case': 3, 'fault_case3_form': 'triangle'}, 'network': {'delay': 0.5},
        'fault_estimate': 'observer',
        'observer': {'max_substep': substep, 'input_step': input_step}}))
    assert (r.diverged_at is None) == bounded, r.diverged_at
    if bounded:
        est = np.interp(r.extras['estimate_t'], r.t, r.fault_torque[:, 0])
        err = r.extras['estimate_f'][:, 0] - est
        assert np.sqrt(np.mean(err ** 2)) < 0.05
