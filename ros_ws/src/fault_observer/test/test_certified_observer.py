"""The certified observer in open loop (plant under a PD on the desired trajectory, no
delay, 200 Hz samples, 1 kHz physics): step, slow sine, no fault; the jump detector beside
both observers over 100 s of case 2; the interface shared with FaultObserver."""
from __future__ import annotations

import numpy as np
import pytest

from fault_observer.certified import CertificateError, CertifiedGains, CertifiedSpec
from fault_observer.certified_observer import CertifiedFaultObserver, make_certified_observer
from fault_observer.jump_detector import JumpDetector, MomentumInnovation
from fault_observer.observer import FAULT_DETECTED, NO_FAULT, FaultObserver
from fault_observer.openloop import run_open_loop, settle_time
from manip_model import ParameterError, ShapeError
from manip_plant.faults import fault_case


@pytest.fixture(scope='module')
def gains():
    return make_certified_observer()[0].gains


def _obs(gains, **kw):
    return CertifiedFaultObserver(gains, **kw)


@pytest.fixture(scope='module')
def case2(gains):
    """100 s of case 2 with the detector watching: certified and paper observers."""
    runs = {}
    for name in ('certified', 'paper'):
        obs = _obs(gains) if name == 'certified' else FaultObserver()
        runs[name] = run_open_loop(obs, fault_case(2), duration=100.0,
                                   detector=JumpDetector(), innovation=MomentumInnovation(),
                                   use_velocity=name == 'certified')
    return runs


def test_step_fault_within_1_percent_in_0_1_s(gains):
    # case 1 (13.5 N m) moved to [5, 35] s; asked: 0.3 s, goal 0.1 s
    r = run_open_loop(_obs(gains), fault_case(1, time_shift=-25.0), duration=12.0)
    assert settle_time(r, 5.0, 12.0, 0.135) <= 0.1
    assert np.max(np.abs(r.f_hat[r.t < 5.0])) < 0.05


def test_step_off_within_1_percent_in_0_1_s(gains):
    r = run_open_loop(_obs(gains), fault_case(1, time_shift=-29.0), duration=33.0)
    assert settle_time(r, 31.0, 33.0, 0.135) <= 0.1


@pytest.mark.slow
def test_slow_sine_rms_error_below_1_percent(case2):
    r = case2['certified']
    m = (r.t >= 30.0) & (r.t <= 75.0)
    rms = np.sqrt(np.mean((r.f_hat[m, 0] - r.f[m, 0]) ** 2))
    assert rms < 0.01 * 13.5
    assert r.events == []     # the detector (default residual) stays silent


@pytest.mark.slow
def test_detector_no_false_alarm_over_100_s_of_case_2_with_either_observer(case2):
    for name, r in case2.items():
        assert r.events == [], (name, r.events)


def test_no_fault_no_estimate(gains):
    obs = _obs(gains)
    r = run_open_loop(obs, None, duration=10.0)
    assert np.max(np.abs(r.f_hat)) < 0.05
    assert obs.detection.first_onset is None and obs.detection.status == NO_FAULT
    assert np.max(np.abs(obs.residual)) < 1e-4 and np.max(np.abs(obs.velocity_residual)) < 1e-2


def test_detection_status_and_onset(gains):
    obs = _obs(gains)
    run_open_loop(obs, fault_case(1, time_shift=-28.0), duration=3.0)
    assert obs.detection.status == FAULT_DETECTED
    assert 2.0 <= obs.detection.first_onset < 2.05


def test_gap_reanchors_to_the_measured_state(gains):
    obs = _obs(gains)
    obs.update(0.0, [0.1, 0.2], [0.0, 0.0], [0.0, 0.0])
    obs.update(1.0, [0.5, 0.6], [1.0, 1.0], [0.3, 0.4])   # 1 s gap > max_step
    assert obs.gaps == 1
    assert np.allclose(obs.x_hat, [0.5, 0.6, 0.3, 0.4]) and np.all(obs.f_hat == 0.0)


def test_non_finite_state_resets(gains):
    obs = _obs(gains)
    obs.update(0.0, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    obs.update(0.005, [0.0, 0.0], [1e308, 1e308], [0.0, 0.0])
    # the bad effort acts over parts of two intervals (the later sample's for 4 ms, then
    # the earlier sample's for 1 ms): each overflow resets to the sample
    obs.update(0.010, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    resets = obs.resets
    obs.update(0.015, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    assert resets >= 1 and obs.resets == resets and np.all(np.isfinite(obs.f_hat))
    assert np.all(np.isfinite(obs.x_hat))
    with pytest.raises(ValueError):
        obs.update(0.020, [np.nan, 0.0], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ShapeError):
        obs.update(0.020, [0.0, 0.0], [0.0, 0.0], [0.0])


def test_projection_bounds_the_estimate(gains):
    obs = _obs(gains, fmax=0.5)
    for k in range(400):  # an arm held still against gravity by nothing: a large "fault"
        obs.update(k * 5e-3, [0.5, 0.5], [0.0, 0.0], [0.0, 0.0])
    assert np.linalg.norm(obs.f_hat) <= 0.5 + 1e-12 and obs.saturated


def test_apply_jump_sets_the_level_and_reanchors(gains):
    obs = _obs(gains)
    obs.update(0.0, [0.1, 0.2], [0.0, 0.0], [0.3, 0.4])
    obs.x_hat = obs.x_hat + 0.01
    obs.apply_jump([5.0])
    assert obs.f_hat[0] == 5.0 and np.allclose(obs.x_hat, [0.1, 0.2, 0.3, 0.4])
    assert obs.jumps == 1


def test_constructor_refuses_what_breaks_the_certificate(gains):
    with pytest.raises(CertificateError):
        make_certified_observer(gains=gains, gamma_a=10.0)
    with pytest.raises(ParameterError):
        CertifiedFaultObserver(object())
    with pytest.raises(ParameterError):
        CertifiedFaultObserver(CertifiedGains(gains.L, np.vstack([gains.Ra, gains.Ra])))
    with pytest.raises(ParameterError):
        make_certified_observer(gains=gains, max_substep=5e-3)
    obs, cert = make_certified_observer(gains=gains, gamma_a=1.2,
                                        spec=CertifiedSpec(), fmax=30.0)
    assert obs.gains.gamma_a == pytest.approx(1.2) and cert.alpha == 20.0 and obs.fmax == 30.0
