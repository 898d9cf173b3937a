"""Delay compensation: the prediction against the truth, and the fast predictor against the
exact one, in the reference loop (plant + delay line + controller)."""
from __future__ import annotations

import numpy as np
import pytest

from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate
import ftc_controller.runtime as runtime_module
from ftc_controller.predictor import CommandHistory, ExactPredictor, IncrementalPredictor


def _prediction_error(scn, after: float = 0.0) -> float:
    """Largest |q_predicted(t_act) - q_true(t_act)| [rad] over the run, for t_act >= after."""
    r = simulate(scn, record_predictions=True)
    pred = r.extras['predictions']
    idx = np.rint(pred[:, 0] / (r.t[1] - r.t[0])).astype(int)
    ok = (idx < len(r.t)) & (pred[:, 0] >= after)
    return float(np.max(np.abs(pred[ok, 1:3] - r.q[idx[ok]])))


@pytest.mark.parametrize('predictor', ['incremental', 'exact'])
def test_prediction_equals_true_state_with_exact_model_no_fault(predictor):
    scn = from_dict({'duration': 3.0, 'plant': {'fault_case': 0},
                     'network': {'delay': 0.5}, 'controller': {'predictor': predictor}})
    assert _prediction_error(scn) < 1e-6


@pytest.mark.parametrize('predictor', ['incremental', 'exact'])
def test_prediction_equals_true_state_while_the_effort_saturates(predictor):
    """Effort limit 12 N m, below what holding the arm up takes at times: the controller
    clips its commands as the plant does, so the predictor integrates the applied torque.
    (Until the first command acts, at td, the plant's saturated timeout policy is a torque of
    the state that no sample reports: predictions from before then are left out.)"""
    scn = from_dict({'duration': 4.0, 'plant': {'fault_case': 0, 'effort_limit': 12.0},
                     'network': {'delay': 0.5}, 'controller': {'predictor': predictor}})
    r = simulate(scn, record_predictions=True)
    saturated = np.mean(np.any(np.abs(r.u) >= 12.0 - 1e-12, axis=1))
    assert saturated > 0.2, saturated  # saturation is active over a good part of the run
    assert _prediction_error(scn, after=1.1) < 1e-6


def test_with_jitter_the_horizon_follows_the_stamps():
    # jitter moves the sample times the predictor starts from; only using the stamps (not
    # an assumed td) keeps the prediction exact
    scn = from_dict({'duration': 3.0, 'plant': {'fault_case': 0},
                     'network': {'delay': 0.5, 'jitter': 0.05}, 'seed': 4})
    assert _prediction_error(scn) < 1e-6


class _Checked(IncrementalPredictor):
    """The fast predictor, compared with the exact re-integration every 50th call."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.exact = ExactPredictor(*args[:4], fault_history=kwargs.get('fault_history',
                                                                        'recorded'))
        self.calls = 0
        self.worst = 0.0

    def record(self, t_act, u, f_hat):
        super().record(t_act, u, f_hat)
        self.exact.record(t_act, u, f_hat)

    def predict(self, *args):
        x = super().predict(*args)
        self.calls += 1
        if self.calls % 50 == 0:
            self.worst = max(self.worst, float(np.max(np.abs(x[:2] - self.exact.predict(*args)[:2]))))
        return x


@pytest.mark.slow
def test_incremental_stays_close_to_exact_in_the_loop(monkeypatch):
    # The case 3 ramp varies within each held step, which the model does not: a small,
    # persistent mismatch. (An unmodelled 2 N m disturbance makes the two differ by ~1 rad:
    # the additive correction is not propagated through the dynamics.)
    checked = []

    def make(kind, arm, N, h, horizon, fault_history):
        checked.append(_Checked(arm, N, h, horizon, fault_history=fault_history))
        return checked[-1]
    # the controller runtime, which the reference loop composes, builds its predictor
    monkeypatch.setattr(runtime_module, 'make_predictor', make)
    scn = from_dict({'duration': 30.0, 'network': {'delay': 0.5},
                     'fault_estimate': 'oracle', 'controller': {'type': 'pdsmc'},
                     'plant': {'fault_case': 3, 'fault_time_shift': -15.0}})
    simulate(scn, fast=False)  # the interpreted loop: it calls the patched predictor
    # the running model is replaced every horizon / (chunk - 1) calls, so what its additive
    # correction does not propagate through the dynamics stays small (measured 1.2e-4 rad)
    assert checked[0].worst < 1e-3, checked[0].worst


def test_command_history_segments_cover_the_interval():
    hist = CommandHistory(horizon=1.0)
    for k in range(5):
        hist.record(0.1 * k, np.full(2, float(k)))
    segs = list(hist.segments(0.05, 0.35, np.full(2, -1.0)))
    assert [(round(a, 9), round(b, 9), u[0]) for a, b, u in segs] == [
        (0.05, 0.1, 0.0), (0.1, 0.2, 1.0), (0.2, 0.3, 2.0), (0.3, 0.35, 3.0)]
    segs = list(hist.segments(-0.2, -0.1, np.full(2, -1.0)))
    assert segs[0][2][0] == -1.0


def test_latest_fault_history_uses_the_newest_estimate_over_the_horizon():
    from manip_model import TwoLinkArm
    arm, N = TwoLinkArm(), np.ones((2, 1))
    rec = ExactPredictor(arm, N, fault_history='recorded')
    lat = ExactPredictor(arm, N, fault_history='latest')
    for k in range(100):
        for p in (rec, lat):
            p.record(k * 1e-3, [5.0, 1.0], [0.1 * k])  # a growing estimate
    x0 = np.array([0.2, 0.1, 0.0, 0.0])
    # 'latest' equals 'recorded' with every piece's estimate replaced by the newest one
    flat = ExactPredictor(arm, N, fault_history='recorded')
    for k in range(100):
        flat.record(k * 1e-3, [5.0, 1.0], [9.9])
    a = lat.predict(0.0, x0, [5.0, 1.0], 0.1, [9.9])
    assert np.allclose(a, flat.predict(0.0, x0, [5.0, 1.0], 0.1, [9.9]), atol=1e-12)
    assert not np.allclose(a, rec.predict(0.0, x0, [5.0, 1.0], 0.1, [9.9]), atol=1e-6)


def test_estimation_metrics_on_a_known_estimate():
    from ftc_analysis.metrics import estimation_metrics, first_detection
    t = np.arange(0.0, 40.0, 0.01)
    truth = np.where((t >= 10.0) & (t < 30.0), 13.5, 0.0)
    # an estimate that follows the truth with a 0.5 s first-order lag
    est = np.zeros_like(t)
    for k in range(1, len(t)):
        est[k] = est[k - 1] + (truth[k] - est[k - 1]) * 0.01 / 0.5
    m = estimation_metrics(t, est, t, truth, threshold=1.0, hold_time=0.1)
    assert m['true_onset'] == pytest.approx(10.0)
    # 1 N m is reached after -0.5 ln(1 - 1/13.5) = 0.0385 s
    assert m['detection_delay'] == pytest.approx(0.04, abs=0.011)
    # outside 3 s after the onset and after the jump down at 30 s: the error left 300 steps
    # of (1 - 0.01 / 0.5) after a jump
    assert m['max_error_after_convergence'] == pytest.approx(13.5 * 0.98 ** 300, rel=0.03)
    assert first_detection(t, np.zeros_like(t), 1.0, 0.1) is None


@pytest.mark.slow  # (conftest.py) more than ~5 s of CPU
def test_an_oracle_a_few_samples_old_tracks_as_one_stamped_at_the_tick(monkeypatch):
    """On the wall clock the true fault reaches the controller a hop after its stamp. Held,
    that age is a torque error the predictor integrates over the whole horizon (case 3's
    ramp, td = 0.5 s, 500 Hz: 3 samples of age doubled joint 2's RMS, measured); carried by
    its slope to when the command acts, the aged oracle tracks as the fresh one."""
    from collections import deque
    orig = runtime_module.ControllerRuntime.on_fault_torque

    def rms(age, extrapolate=True):
        queue = deque()

        def aged(self, stamp_ns, effort, now=None):
            queue.append((stamp_ns, effort))
            return orig(self, *queue.popleft(), now) if len(queue) > age else True
        monkeypatch.setattr(runtime_module.ControllerRuntime, 'on_fault_torque', aged)
        scn = from_dict({'duration': 8.0,
                         'rates': {'physics': 1000.0, 'publish': 500.0, 'control': 500.0},
                         'plant': {'fault_case': 3, 'fault_time_shift': -18.0},
                         'network': {'delay': 0.5}, 'fault_estimate': 'oracle',
                         'controller': {'fault_extrapolation': extrapolate}})
        r = simulate(scn, fast=False)  # the interpreted loop: it calls the patched method
        late = r.t > 3.0  # the ramp runs from 2 s
        return np.sqrt(np.mean((r.q_des[late] - r.q[late]) ** 2, axis=0))
    fresh, aged_carried, aged_held = rms(0), rms(3), rms(3, extrapolate=False)
    assert np.all(aged_carried <= 1.05 * fresh), (aged_carried, fresh)
    assert aged_held[1] > 1.5 * fresh[1], (aged_held, fresh)  # the age, held, shows


@pytest.mark.parametrize('predictor', ['incremental', 'exact'])
def test_with_the_exact_model_and_the_true_fault_the_delay_costs_almost_nothing(predictor):
    """With the model exact and the true fault known, a predictor can give the law the
    present state, so td = 0.5 s should track as td = 0 does: fault case 3 printed (its ramps,
    the jump at 50 s, the end at 80 s), PDSMC, 200 Hz, 100 s, RMS from 5 s. Measured 1.05x /
    1.06x (incremental) and 1.013x / 1.042x (exact): errors of 1e-5 rad on RMS of 2e-3. (Pieces closed on the right and held at
    their start would give 1.9x / 4.4x with the exact predictor: docs/fault_tolerance.md.)"""
    def rms(td):
        r = simulate(from_dict({
            'duration': 100.0, 'rates': {'physics': 1000.0, 'publish': 200.0,
                                         'control': 200.0},
            'plant': {'fault_case': 3, 'fault_case3_form': 'printed'},
            'network': {'delay': td}, 'fault_estimate': 'oracle',
            'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor',
                           'predictor': predictor}}), fast=True)
        assert r.diverged_at is None
        late = r.t >= 5.0
        return np.sqrt(np.mean((r.q_des - r.q)[late] ** 2, axis=0))
    ratio = rms(0.5) / rms(0.0)
    assert np.all(ratio <= 1.08), ratio  # what is left: the fault's variation in a piece
    assert np.all(ratio >= 0.99), ratio  # no better than the undelayed loop: the truth
