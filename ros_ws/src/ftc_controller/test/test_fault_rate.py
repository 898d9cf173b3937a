"""The fault-estimate slope and its use across the delay (pure)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ftc_controller.fault_rate import FaultRateEstimator
from ftc_controller.laws import make_law
from ftc_controller.loop import DelayCompensatedLaw
from ftc_controller.predictor import ExactPredictor
from manip_model import ParameterError, SinusoidalTrajectory, TwoLinkArm


def test_slope_of_a_ramp_is_exact_and_waits_for_half_a_window():
    est = FaultRateEstimator(1, window=0.5)
    rates = [est.update(t, [3.0 + 0.7 * t]).copy() for t in np.arange(0, 2, 0.005)]
    assert np.all(np.array(rates[:49]) == 0.0)  # under 0.25 s of history
    assert rates[-1][0] == pytest.approx(0.7, abs=1e-9)


def test_slope_is_clipped_and_reset_when_time_goes_back():
    est = FaultRateEstimator(1, window=0.5, max_rate=5.0)
    for t in np.arange(0, 1, 0.005):
        est.update(t, [0.0 if t < 0.8 else 18.0])  # a jump
    assert est.rate[0] == 5.0
    est.update(0.1, [0.0])
    assert est.rate[0] == 0.0
    with pytest.raises(ParameterError):
        FaultRateEstimator(1, window=0.0)


def test_extrapolated_latest_estimate_predicts_a_ramp_fault_as_if_known():
    """Pieces get f_hat + rate (t - t_s): for a linear fault that is the truth on every piece,
    the same prediction as the recorded history of the true fault."""
    arm, N = TwoLinkArm(), np.ones((2, 1))
    slope, f0, t_s = 0.7, 5.0, 1.0
    truth = ExactPredictor(arm, N, fault_history='recorded')
    extrap = ExactPredictor(arm, N, fault_history='latest')
    h = 1e-3
    rng = np.random.default_rng(0)
    for k in range(500):
        t = t_s + k * h
        u = rng.normal(size=2)
        f_mid = f0 + slope * (t + 0.5 * h - t_s)  # the true fault at the piece's midpoint
        truth.record(t, u, [f_mid])
        extrap.record(t, u, [123.0])  # ignored by 'latest'
    x0 = np.array([0.1, -0.2, 0.3, 0.0])
    a = truth.predict(t_s, x0, [0.0, 0.0], t_s + 0.5, [f0])
    b = extrap.predict(t_s, x0, [0.0, 0.0], t_s + 0.5, [f0], [slope])
    assert np.max(np.abs(a - b)) < 1e-9
    flat = extrap.predict(t_s, x0, [0.0, 0.0], t_s + 0.5, [f0])
    assert np.max(np.abs(flat[:2] - a[:2])) > 1e-3  # without the slope: the lag shows


def test_law_compensates_the_estimate_carried_to_when_the_command_acts():
    arm, N = TwoLinkArm(), np.ones((2, 1))
    law = make_law('pdsmc', arm, N, {}, 'corrected', True)
    loop = DelayCompensatedLaw(law, ExactPredictor(arm, N, fault_history='latest'),
                               SinusoidalTrajectory(), 0.001, True)
    x = np.array([0.1, 0.2, 0.0, 0.0])
    tick = loop.command(1.5, 1.0, x, [0.0, 0.0], [2.0], [0.7])
    desired = SinusoidalTrajectory().sample(tick.t_act)
    expected = law.torque_unchecked(tick.x_law[:2], tick.x_law[2:], desired,
                                    [2.0 + 0.7 * 0.501])
    assert np.allclose(tick.u, expected, atol=1e-12)


def _reference_rates(window, max_rate, jump_threshold, points):
    """The documented behaviour on a deque and numpy's polyfit: the slope after each point."""
    from collections import deque
    win, line, rate, jumps, out = deque(), None, np.zeros(2), 0, []
    for t, f in points:
        if win and t <= win[-1][0]:
            if t == win[-1][0]:
                out.append((rate.copy(), jumps))
                continue
            win, line, rate = deque(), None, np.zeros(2)
        if line is not None or win:
            t0, f0, slope = line if line is not None else (*win[-1], 0.0)
            if np.max(np.abs(f - (f0 + slope * (t - t0)))) > jump_threshold:
                jumps += 1
                win, line, rate = deque(), None, np.zeros(2)
        win.append((t, f))
        while win[0][0] < t - window:
            win.popleft()
        if len(win) >= 3 and t - win[0][0] >= 0.5 * window:
            ts, fs = np.array([p[0] for p in win]), np.array([p[1] for p in win])
            rate = np.clip(np.polyfit(ts, fs, 1)[0], -max_rate, max_rate)
            line = (t, np.polyval(np.polyfit(ts, fs, 1), t), rate)
        out.append((rate.copy(), jumps))
    return out


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([0.0, 0.001, 0.004, 0.01, -0.3]),
                          st.floats(-20, 20, allow_nan=False), st.booleans()),
                min_size=1, max_size=600))
def test_the_compiled_window_is_the_documented_estimator(steps):
    """Random estimates (ramps, jumps, repeated and backward times, more points than the
    initial room of 4): the compiled update gives the slope and jump count of the documented
    behaviour, computed on a deque with numpy's least squares."""
    est = FaultRateEstimator(2, window=0.05, max_rate=50.0, jump_threshold=5.0, capacity=4)
    t, level, points = 1.0, 0.0, []
    for dt, v, jump in steps:
        t = max(t + dt, 0.0)
        level = v if jump else level
        points.append((t, np.array([level + 3.0 * t, -2.0 * t + 0.01 * v])))
    for (t, f), (rate, jumps) in zip(points, _reference_rates(0.05, 50.0, 5.0, points)):
        got = est.update(t, f)
        assert np.allclose(got, rate, rtol=1e-7, atol=1e-7)
        assert est.jumps == jumps


@pytest.mark.parametrize('age_ms', [0, 3, 7])
@pytest.mark.parametrize('latency_ms', [1.0, 3.0])
def test_the_oracle_is_carried_from_its_stamp_to_the_middle_of_each_piece(age_ms, latency_ms):
    """The true fault of a ramp arrives `age_ms` after its stamp (a hop on the wall clock).
    Every piece of the predictor's history, from one entry to the next (a tick's split, a
    command's instant), holds u + N f at the piece's middle exactly, the ramp's mean over it,
    whether the command acts before the next tick (latency 1 ms, period 2 ms) or after it
    (3 ms): the same as for an oracle stamped at the tick. Its age costs nothing."""
    from ftc_controller.runtime import ControllerRuntime
    ctl = ControllerRuntime.from_overrides(
        fault_estimate_source='oracle', delay_compensation='predictor', control_rate=500.0,
        time_origin=0.0, max_stamp_offset=5.0, command_latency=latency_ms * 1e-3)
    slope, period_ns, age_ns = 0.7, 2_000_000, age_ms * 1_000_000
    f = lambda t: 2.0 + slope * t  # noqa: E731
    x = np.array([0.1, 0.2, 0.0, 0.0])
    held_u = {}  # history entry time -> the command held on its piece
    last_u = None
    for k in range(1, 800):
        now_ns = k * period_ns
        if now_ns > 500_000_000:
            ctl.on_sample(now_ns - 500_000_000, x, np.zeros(2), now_ns * 1e-9)
        stamp = now_ns - age_ns
        if stamp > 0:
            ctl.on_fault_torque(stamp, ctl.N @ [f(stamp * 1e-9)], now_ns * 1e-9)
        if last_u is not None:
            held_u[now_ns * 1e-9] = last_u  # a split at the tick keeps the last command
        out = ctl.tick(now_ns * 1e-9, now_ns * 1e-9, now_ns)
        if out.u is not None:
            held_u[out.tick.t_act] = last_u = out.u
    hist = ctl.predictor.history
    T, U = hist.t, hist.u
    checked = 0
    for i in range(len(T) - 1):
        if T[i] < 1.0 or T[i] not in held_u:  # the estimate's slope known from 1 s on
            continue
        mid = 0.5 * (T[i] + T[i + 1])
        assert np.allclose(U[i] - held_u[T[i]], ctl.N @ [f(mid)], rtol=0, atol=1e-9), (i, T[i])
        checked += 1
    assert checked > 100
    held = ControllerRuntime.from_overrides(
        fault_estimate_source='oracle', delay_compensation='predictor', control_rate=500.0,
        fault_extrapolation=False)
    assert held.rate is None  # without extrapolation, the newest truth as it is
