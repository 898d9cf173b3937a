"""The observer on recorded closed-loop trajectories (reference loop, td = 0, oracle control):
no fault, the three fault cases of section 5.1, paper and LMI gains, bad input."""
from __future__ import annotations

import numpy as np
import pytest

from fault_observer.lmi import LMIInputs, design
from fault_observer.observer import NO_FAULT, FaultObserver, ObserverGains
from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate


# The observer reads a recorded run (the controller does not use it), so it is started where
# its claim begins: on case 0 from t = 0, on cases 1 and 2 five seconds before the onset (the
# no-fault claim gives it two), and run as long as the claim needs: the constant fault 15 s
# (onset 30 s), the slow sine (onset 25 s, period 12.6 s) two periods from 5 s after onset.
START = {0: 0.0, 1: 25.0, 2: 20.0}
END = {0: 10.0, 1: 45.0, 2: 55.0}


@pytest.fixture(scope='module')
def runs():
    return {c: simulate(from_dict({'duration': END[c], 'network': {'delay': 0.0},
                                   'plant': {'fault_case': c},
                                   'controller': {'delay_compensation': 'none'}}))
            for c in (0, 1, 2)}


@pytest.fixture(scope='module')
def lmi_gains():
    # The LMI's Ra is 4-18x the paper's: Gamma_a = 1000 would make forward Euler at 1 kHz
    # unstable with it, so the LMI gains run at Gamma_a = 100.
    d = design(LMIInputs.for_arm())
    return ObserverGains(L=d.L, Ra=d.Ra, gamma_a=100.0)


def _estimate(run, gains, start=0.0):
    """The observer started at `start` [s] on the run's samples from then on."""
    obs = FaultObserver(gains=gains)
    k = np.searchsorted(run.t, start)
    f_hat = np.full(len(run.t), np.nan)
    f_hat[k:] = [obs.update(t, q, u)[0] for t, q, u in zip(run.t[k:], run.q[k:], run.u[k:])]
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
    # and 31.18 s (LMI gains, Gamma_a 100) when started at t = 0
    r = runs[1]
    obs, _, err = _estimate(r, ObserverGains() if which == 'paper' else lmi_gains, START[1])
    window = r.t >= 30.0 + settle
    assert np.max(np.abs(err[window])) < 0.135
    # (the start's own transient may raise a first alarm: the onset is the current one's)
    assert 30.0 <= obs.detection.onset < 30.2


# measured RMS / amplitude: 1.0 % (paper gains, Gamma_a 1000); LMI gains at Gamma_a 100: < 15 %
@pytest.mark.slow
@pytest.mark.parametrize('which,bound', [('paper', 0.02), ('lmi', 0.15)])
def test_slow_sine_rms_error_small(runs, lmi_gains, which, bound):
    # from 5 s after onset (25 s), two periods of the sine
    r = runs[2]
    _, _, err = _estimate(r, ObserverGains() if which == 'paper' else lmi_gains, START[2])
    m = r.t >= 30.0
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


@pytest.mark.slow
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
