"""ControllerRuntime without ROS: input hygiene and the staleness rule for estimates."""
from __future__ import annotations

import numpy as np
import pytest

from ftc_controller.runtime import ControllerRuntime

X = np.array([0.1, 0.2, 0.0, 0.0])
U = np.zeros(2)


def _runtime(**overrides) -> ControllerRuntime:
    return ControllerRuntime.from_overrides(delay_compensation='none',
                                            fault_estimate_source='observer', **overrides)


@pytest.mark.parametrize('policy', ['hold', 'zero'])
def test_a_dead_observer_is_noticed_and_the_stale_estimate_policy_applied(policy):
    rt = _runtime(estimate_timeout=0.5, stale_estimate_policy=policy)
    rt.on_fault_torque(0, [5.0, 5.0])
    with_estimate = without = None
    for k in range(200):  # samples every 5 ms for 1 s, the estimate never again
        t_ns = k * 5_000_000
        assert rt.on_sample(t_ns, X, U, t_ns * 1e-9) == ''
        out = rt.tick(t_ns * 1e-9, t_ns * 1e-9)
        if k == 50:
            with_estimate = out.u
        if k == 150:
            without = out.u
    assert rt.counters.stale_estimate_ticks == 200 - 101  # from 0.505 s on
    level, message, _ = rt.health(1.0)
    assert level == 1 and 'estimate stale' in message
    # hold: the last estimate (f = 5 N m) still compensated; zero: none
    f = np.linalg.lstsq(rt.N, np.array([5.0, 5.0]), rcond=None)[0]
    ref = _runtime().law.torque(X[:2], X[2:], rt.trajectory.sample(0.75),
                                f if policy == 'hold' else np.zeros(1))
    assert np.allclose(without, ref)
    other = _runtime().law.torque(X[:2], X[2:], rt.trajectory.sample(0.75),
                                  np.zeros(1) if policy == 'hold' else f)
    assert not np.allclose(without, other)


def test_samples_far_from_the_clock_are_dropped_and_later_ones_taken():
    rt = _runtime(max_stamp_offset=10.0)
    assert 'from the clock' in rt.on_sample(3600 * 10**9, X, U, 1.0)
    assert rt.on_sample(1_000_000_000, X, U, 1.0) == ''
    assert 'from the clock' in rt.on_sample(0, X, U, 20.0)
    assert rt.counters.samples == 1 and rt.counters.samples_dropped == 2


def test_a_sample_from_the_future_is_dropped_beyond_the_future_bound_only():
    rt = _runtime(max_stamp_offset=10.0, max_future_stamp=0.1)
    assert 'from the clock' in rt.on_sample(1_200_000_000, X, U, 1.0)  # 0.2 s ahead
    assert rt.last_stamp_ns < 0  # never adopted as the reference
    assert rt.on_sample(1_050_000_000, X, U, 1.0) == ''  # 50 ms ahead: skew, taken
    assert rt.on_sample(1_100_000_000, X, U, 1.2) == ''
    assert rt.counters.samples == 2 and rt.counters.samples_dropped == 1


def test_a_sample_that_breaks_the_model_gives_no_command_and_the_next_one_works():
    rt = ControllerRuntime.from_overrides(fault_estimate_source='zero')  # with the predictor
    huge = np.array([0.1, 0.2, 1e200, -1e200])
    assert rt.on_sample(0, huge, U, 0.5) == ''
    out = rt.tick(0.5, 0.5)
    assert out.u is None and rt.counters.model_errors == 1
    assert rt.on_sample(5_000_000, X, U, 0.505) == ''
    out = rt.tick(0.505, 0.505)
    assert out.u is not None and np.all(np.isfinite(out.u))


def test_a_learned_model_drives_the_law_and_the_predictor_and_bad_ones_are_dropped():
    from manip_model import TwoLinkArm
    from manip_model.identification import base_parameters
    from ftc_controller.laws import make_law
    learned_arm = TwoLinkArm(m1=0.8, m2=1.3, viscous=(0.5, 0.4), coulomb=(1.0, 0.9))
    rt = ControllerRuntime.from_overrides(fault_estimate_source='observer',
                                          model_source='observer')
    theta = base_parameters(learned_arm)
    # dropped, counted, the model unchanged: wrong length, non-finite, no arm has it
    for bad in (theta[:5], np.r_[theta[:8], np.nan], np.r_[-1.0, theta[1:]]):
        assert not rt.on_model(1_000, bad)
    assert rt.counters.models_dropped == 3 and rt.law.arm == rt.arm
    assert rt.on_model(2_000, theta) and rt.model_stamp_ns == 2_000
    assert not rt.on_model(1_000, theta)  # older than the one it holds
    # the law's torque is the torque of a law built on that arm, friction compensated
    x, desired = np.array([0.3, -0.2, 0.7, -0.4]), rt.trajectory.sample(1.0)
    ref = make_law('pdsmc', learned_arm, rt.N).torque(x[:2], x[2:], desired, np.zeros(1))
    np.testing.assert_allclose(rt.law.torque(x[:2], x[2:], desired, np.zeros(1)), ref,
                               rtol=1e-12, atol=1e-12)
    assert np.allclose(rt.predictor._params, learned_arm.params)
    # lockstep: a tick waits for the model of the newest released sample too
    rt.on_sample(5_000_000, X, U, 5e-3)
    rt.on_fault_torque(5_000_000, [0.0, 0.0])
    assert not rt.lockstep_ready(5_000_000, 5_000_000)
    assert rt.on_model(5_000_000, theta) and rt.lockstep_ready(5_000_000, 5_000_000)


def _compensated(rt, u, t) -> float:
    """The f the law compensated in command u at time t (the laws are affine in f)."""
    law, desired = _runtime(controller='pd_comp').law, rt.trajectory.sample(t)
    u0 = law.torque(X[:2], X[2:], desired, np.zeros(1))
    d = law.torque(X[:2], X[2:], desired, np.ones(1)) - u0
    return float(np.dot(u - u0, d) / np.dot(d, d))


@pytest.mark.parametrize('takeover', [2.0, 0.0])
def test_a_killed_observer_is_carried_by_its_slope_and_a_restarted_one_takes_over_smoothly(
        takeover):
    """A ramp f = 0.35 t estimated every 5 ms up to 2 s; the observer dead for 3 s, then
    restarted: its estimate starts from 0 and converges to the ramp (time constant 0.2 s).
    While dead, the compensated f follows the slope (bounded by stale_carry_bound); the
    restarted estimate takes over along a 2 s smoothstep without a step, where taking it at
    once (takeover 0) steps by the whole held value. The take-over waits until the live
    estimate is within estimate_takeover_tolerance (0.1 N m) of the held one."""
    rt = _runtime(controller='pd_comp', estimate_timeout=0.1, stale_carry_bound=0.5,
                  estimate_takeover_time=takeover,
                  estimate_takeover_tolerance=0.1 if takeover else 1e6)
    N = rt.N[:, 0]
    f_used, ts = [], []
    for k in range(1600):  # 8 s of samples at 200 Hz
        t_ns = k * 5_000_000
        t = t_ns * 1e-9
        if t < 2.0:
            f = 0.35 * t
        elif t >= 5.0:
            f = 0.35 * t * (1.0 - np.exp(-(t - 5.0) / 0.2))
        else:
            f = None  # dead
        assert rt.on_sample(t_ns, X, U, t) == ''
        if f is not None:
            assert rt.on_fault_torque(t_ns, list(N * f), t)
        out = rt.tick(t, t)
        f_used.append(_compensated(rt, out.u, t))
        ts.append(t)
    f_used, ts = np.array(f_used), np.array(ts)
    dead = (ts >= 2.2) & (ts < 5.0)
    # carried by the slope from 0.7 N m at 2 s, the carried change capped at 0.5 N m
    expected = 0.35 * (2.0 - 0.005) + np.minimum(0.35 * (ts[dead] - 1.995), 0.5)
    assert np.allclose(f_used[dead], expected, atol=1e-6)
    assert rt.counters.stale_estimate_ticks > 0
    steps = np.abs(np.diff(f_used))[ts[1:] >= 4.9]
    if takeover:
        assert steps.max() < 0.02, steps.max()  # about 1.2 N m / s at most
        # held (and carried) until the live estimate is within 0.1 N m of it
        held_value = 0.35 * 1.995 + 0.5
        restarted = 0.35 * ts * (1 - np.exp(-(ts - 5.0) / 0.2))
        within = np.flatnonzero((ts >= 5.0) & (np.abs(restarted - held_value) <= 0.1))[0]
        waited = rt.counters.takeover_ticks - 400
        assert waited == within - np.flatnonzero(ts >= 5.0)[0], waited
        held = (ts >= 5.0) & (ts < 5.0 + waited * 0.005)
        assert np.allclose(f_used[held], held_value)
        late = ts >= 7.5  # taken over by then
        assert np.allclose(f_used[late], 0.35 * ts[late] * (1 - np.exp(-(ts[late] - 5) / 0.2)))
    else:
        assert steps.max() > 1.0  # the held 1.2 N m dropped to the restarted observer's 0
        assert rt.counters.takeover_ticks == 0


def test_a_stale_estimate_decays_only_when_old():
    from ftc_controller.estimate_hold import EstimateHold
    hold = EstimateHold(carry_bound=1.0, hold_time=10.0, decay_time=5.0, takeover_time=1.0)
    f = np.array([4.0])
    assert hold.stale(10.0, f, 0.0, np.array([0.5]))[0] == pytest.approx(5.0)  # capped at +1
    assert hold.stale(15.0, f, 0.0, np.array([0.5]))[0] == pytest.approx(5.0 * np.exp(-1.0))
    assert hold.stale(5.0, f, 0.0, None)[0] == 4.0  # no slope known: held as it was


def test_a_first_estimate_after_the_first_samples_is_taken_at_once():
    """A (re)started controller whose samples come before any estimate has nothing to hold:
    its first estimate is compensated from the tick it arrives, with no take-over."""
    rt = _runtime(controller='pd_comp', estimate_timeout=0.1)
    for k in range(100):  # 0.5 s of samples, no estimate: stale, nothing held
        t_ns = k * 5_000_000
        rt.on_sample(t_ns, X, U, t_ns * 1e-9)
        rt.tick(t_ns * 1e-9, t_ns * 1e-9)
    assert rt.counters.stale_estimate_ticks > 0 and rt.hold.held is None
    t_ns = 100 * 5_000_000
    rt.on_sample(t_ns, X, U, t_ns * 1e-9)
    assert rt.on_fault_torque(t_ns, [13.5, 13.5], t_ns * 1e-9)
    out = rt.tick(t_ns * 1e-9, t_ns * 1e-9)
    assert _compensated(rt, out.u, t_ns * 1e-9) == pytest.approx(13.5)
    assert rt.counters.takeover_ticks == 0
