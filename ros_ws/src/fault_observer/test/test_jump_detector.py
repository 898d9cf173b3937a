"""The jump detector: the momentum residual against the plant, the CUSUM rules on synthetic
sequences, and an 18 N m step detected within 50 ms of data with either observer (whose
estimate then re-converges at once). The 100 s no-false-alarm check on case 2 is in
test_certified_observer (it shares the runs)."""
from __future__ import annotations

import numpy as np
import pytest

from fault_observer.certified_observer import make_certified_observer
from fault_observer.jump_detector import SCALE_WARMUP, JumpDetector, MomentumInnovation
from fault_observer.observer import FaultObserver
from fault_observer.openloop import run_open_loop, settle_time
from hypothesis import given, settings
from hypothesis import strategies as st

from manip_model import ParameterError, TwoLinkArm
from manip_plant.faults import ConstantFault, fault_case

T = 0.005  # 200 Hz


def _feed(det, values, t0=0.0):
    return [(k, ev) for k, v in enumerate(values)
            if (ev := det.update(t0 + k * T, [v])) is not None]


# the detector learns the noise over its first SCALE_WARMUP changes and raises nothing then
WARM = SCALE_WARMUP + 2


def _feed_warm(det, values):
    """_feed after WARM samples of the first value; indices and times as if they were not."""
    values = list(values)
    hits = _feed(det, [values[0]] * WARM + values, t0=-WARM * T)
    return [(k - WARM, ev) for k, ev in hits]


@settings(max_examples=80, deadline=None)
@given(q=st.tuples(st.floats(-4, 4), st.floats(-4, 4)), dq=st.tuples(st.floats(-8, 8),
                                                                        st.floats(-8, 8)))
def test_momentum_terms_are_the_arms_matrices(q, dq):
    # p = M(q) dq and beta = C(q, dq)' dq - g(q), with M, C and g as TwoLinkArm builds them
    arm = TwoLinkArm(l1=0.9, l2=0.6, m1=1.3, m2=0.7)
    p, beta = MomentumInnovation(arm)._momentum(np.array(q), np.array(dq))
    dq = np.array(dq)
    np.testing.assert_allclose(p, arm.mass_matrix(q) @ dq, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(beta, arm.coriolis_matrix(q, dq).T @ dq - arm.gravity(q),
                               rtol=1e-13, atol=1e-11)


def test_momentum_residual_measures_the_fault():
    inn = MomentumInnovation()
    r = run_open_loop(None, fault_case(2, time_shift=-24.0), duration=6.0)
    f_bar = [(t, inn.update(t, x[:2], x[2:], u)) for t, x, u in zip(r.t, r.x, r.u)]
    t = np.array([a for a, b in f_bar if b is not None])
    fb = np.array([b[0] for a, b in f_bar if b is not None])
    f_mid = np.array([fault_case(2, time_shift=-24.0)(s - 0.5 * T)[0] for s in t])
    on = t > 1.01                     # fault on from 1 s: the interval mean of f
    assert np.max(np.abs(fb[on] - f_mid[on])) < 2e-3
    assert np.max(np.abs(fb[t < 0.999])) < 1e-3
    assert np.max(np.abs(inn.consistency)) < 1e-3   # N = [1, 1] explains it


def test_step_is_reported_one_sample_after_it_shows():
    det = JumpDetector()
    hits = _feed_warm(det, [2.0] * 20 + [20.0] * 20)
    assert len(hits) == 1
    k, ev = hits[0]
    assert k == 21 and ev.onset == pytest.approx(20 * T) and ev.samples == 2
    assert ev.level[0] == 20.0 and ev.delta[0] == pytest.approx(18.0)


@pytest.mark.parametrize('window', [1, 10])
def test_rearmed_a_level_that_moved_with_the_model_is_no_jump(window):
    # the same 18 N m step in the measurement: an alarm, unless the detector is rearmed at it
    # (the model moved under the measurement); the noise scale it learnt is kept
    levels = [2.0] * 30 + [20.0] * 40
    det = JumpDetector(window=window)
    assert len(_feed_warm(det, levels)) == 1
    det = JumpDetector(window=window)
    _feed_warm(det, levels[:30])
    scale = det.noise_std.copy()
    det.rearm()
    assert _feed(det, levels[30:], t0=30 * T) == []
    assert np.array_equal(det.noise_std, scale)
    # and it watches again once its window has filled: a later step is found
    hits = _feed(det, [-5.0] * 20, t0=70 * T)
    assert len(hits) == 1 and hits[0][1].delta[0] == pytest.approx(-25.0)


def test_step_inside_an_interval_gives_the_full_level():
    # the first sample holds 30 % of the jump, the second the whole of it
    det = JumpDetector()
    hits = _feed_warm(det, [0.0] * 10 + [-5.4] + [-18.0] * 10)
    assert len(hits) == 1 and hits[0][0] == 11 and hits[0][1].level[0] == -18.0


def test_no_alarm_while_the_residual_stays_below_the_drift():
    rng = np.random.default_rng(5)
    det = JumpDetector(jump_min=6.0)
    assert det.kappa == 1.5
    steps = rng.uniform(-1.5, 1.5, 20000)            # |r| <= kappa at every sample
    assert _feed(det, np.cumsum(steps)) == []
    t = np.arange(20000) * T                         # case 2 at 200 Hz, onset and end jumps
    f = np.where((t >= 25) & (t <= 75), 13.5 * np.sin(0.5 * t), 0.0)
    assert _feed(JumpDetector(), f) == []


def test_every_jump_of_jump_min_is_flagged_split_or_not():
    for first in np.linspace(0.0, 1.0, 11):          # share of the jump in the first sample
        det = JumpDetector(jump_min=6.0)
        hits = _feed_warm(det, [1.0] * 5 + [1.0 + 6.01 * first] + [7.01] * 5)
        assert len(hits) == 1 and hits[0][1].level[0] == pytest.approx(7.01)
    assert len(_feed_warm(JumpDetector(jump_min=6.0), [0.0] * 5 + [4.6] * 5)) == 1
    assert _feed_warm(JumpDetector(jump_min=6.0), [0.0] * 5 + [4.4] * 5) == []  # < 3/4 jump_min


def test_estimate_reference_needs_the_prior():
    det = JumpDetector(reference='estimate')
    with pytest.raises(ParameterError):
        det.update(0.0, [1.0])
    for k in range(WARM):
        assert det.update(k * T, [0.0], [0.0]) is None
    assert det.update(WARM * T, [20.0], [0.0]) is None
    ev = det.update((WARM + 1) * T, [20.0], [0.0])
    assert ev is not None and ev.level[0] == 20.0
    with pytest.raises(ParameterError):
        JumpDetector(reference='nope')
    with pytest.raises(ParameterError):
        JumpDetector(jump_min=0.0)


@pytest.fixture(scope='module')
def certified_gains():
    return make_certified_observer()[0].gains


@pytest.mark.parametrize('observer', ['certified', 'paper'])
@pytest.mark.parametrize('case', ['case3_printed_jump', 'step_18_off_grid'])
def test_18_nm_step_detected_within_50_ms(observer, case, certified_gains):
    if case == 'case3_printed_jump':
        # the printed case 3 jumps from 21 to 3 N m at its t = 50 s: moved to t = 5 s
        fault, t_jump, level = fault_case(3, time_shift=-45.0), 5.0, 3.0
    else:
        # 0 -> 18 N m between two samples (at 2.0023 s)
        fault, t_jump, level = ConstantFault(magnitude=18.0, t_on=2.0023, t_off=1e9), 2.0023, 18.0
    obs = (make_certified_observer(gains=certified_gains)[0] if observer == 'certified'
           else FaultObserver())
    r = run_open_loop(obs, fault, duration=t_jump + 0.5, detector=JumpDetector(),
                      innovation=MomentumInnovation(), use_velocity=observer == 'certified')
    after = [ev for ev in r.events if ev.t > t_jump]
    assert len(after) == 1, r.events
    ev = after[0]
    assert ev.t - t_jump <= 0.05 and ev.onset <= t_jump + T + 1e-9
    assert abs(ev.level[0] - level) < 0.05
    # the estimate is at the new level (within 1 % of 18 N m) from the event on, for the
    # 0.2 s after it (the paper's gains then lag a ramp by more than that)
    assert settle_time(r, t_jump, t_jump + 0.2, 0.18) <= ev.t - t_jump + 1e-9


def _momentum_noise(n, sigma_v=0.01, inertia=2.5, seed=0):
    """f_bar's noise from white velocity noise: the momentum difference over a sample,
    inertia (n_k - n_k-1) sigma_v / T (about 7 N m rms at 200 Hz)."""
    v = np.random.default_rng(seed).normal(0.0, sigma_v, n + 1)
    return inertia * np.diff(v) / T


def test_the_momentum_terms_hold_the_models_friction():
    # beta = C' dq - g - F(dq): a model with friction, as a learned one has
    arm = TwoLinkArm(viscous=(0.5, 0.3), coulomb=(1.0, 0.7))
    q, dq = np.array([0.3, -0.4]), np.array([0.8, -1.1])
    _, beta = MomentumInnovation(arm)._momentum(q, dq)
    np.testing.assert_allclose(beta, arm.coriolis_matrix(q, dq).T @ dq - arm.gravity(q)
                               - arm.friction(dq), rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize('window', [1, 10])
def test_no_alarm_on_velocity_noise_over_1000_s(window):
    # the noise floor: 200 000 samples of the noise alone (no fault) raise nothing, although
    # the noise is many times the drift and the threshold of jump_min = 6 N m
    noise = _momentum_noise(200_000, seed=window)
    det = JumpDetector(jump_min=6.0, window=window)
    assert np.std(np.diff(noise)) > 4 * det.threshold
    assert _feed(det, noise) == []
    # the scale it learnt is the noise's: std of the one-step change, within the 15 % a
    # running mean over ~100 samples spreads by
    assert det.noise_std[0] == pytest.approx(np.std(np.diff(noise)), rel=0.15)


@pytest.mark.parametrize('seed', range(5))
def test_an_18_nm_step_on_noise_is_found_within_0_1_s_with_a_window(seed):
    n, k0 = 6000, 4000 + 37 * seed
    f = np.where(np.arange(n) >= k0, 3.0 - 18.0, 3.0)   # case 3's jump: 21 -> 3 N m
    det = JumpDetector(jump_min=6.0, window=10)
    events = _feed(det, f + _momentum_noise(n, seed=100 + seed))
    assert len(events) == 1
    k, ev = events[0]
    assert k0 <= k <= k0 + 0.1 / T
    # the level is the window's mean: the noise averaged over 10 samples, not one sample's
    assert ev.level[0] == pytest.approx(-15.0, abs=2.0)
    assert ev.delta[0] == pytest.approx(-18.0, abs=2.5)


def test_a_window_of_one_is_the_sample_by_sample_detector():
    # noiseless, the floor never binds: the window-1 detector reports a step one sample
    # after it shows, at its level, as the design says; nothing before it has learnt the
    # noise (a step in its first samples is the observer's to follow)
    f = np.where(np.arange(400) >= 200, 13.5, 0.0)
    events = _feed(JumpDetector(jump_min=6.0), f)
    assert [(k, float(ev.level[0])) for k, ev in events] == [(201, 13.5)]
    early = np.where(np.arange(400) >= 50, 13.5, 0.0)
    assert _feed(JumpDetector(jump_min=6.0), early) == []
