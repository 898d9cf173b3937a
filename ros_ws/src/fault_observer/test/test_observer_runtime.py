"""ObserverRuntime with the certified observer: its sample (certified_observer.observe_sample,
the one composition the compiled reference loop runs too) is the observer, the innovation and
the CUSUM composed by hand, a jump applied; and a non-finite sample restarts it cleanly."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fault_observer.jump_detector import JumpDetector, MomentumInnovation
from fault_observer.openloop import run_open_loop
from fault_observer.params import SPEC
from fault_observer.runtime import ALL_DROPPED_AFTER, ObserverRuntime, build_observer
from manip_plant.faults import fault_case


@pytest.fixture(scope='module')
def samples():
    # an 18 N m step at 1 s (case 1, scaled and moved), sampled at 200 Hz
    r = run_open_loop(None, fault_case(1, scale=18.0 / 13.5, time_shift=-29.0), duration=2.0)
    return r.t, r.x, r.u


def _params(**overrides):
    return SPEC.resolve({'design': 'certified', 'jump_detection': True, **overrides})


def test_the_runtimes_sample_is_the_observer_innovation_and_cusum_composed(samples):
    p = _params()
    rt = ObserverRuntime(p)
    obs = build_observer(p)
    inn = MomentumInnovation(obs.arm, obs.N, input_step=p['input_step'])
    det = JumpDetector(obs.N.shape[1], jump_min=p['jump_min'])
    jumps = 0
    for t, x, u in zip(*samples):
        assert rt.on_sample(float(t), x, u) == ''
        obs.update(float(t), x[:2], u, x[2:])
        f_bar = inn.update(float(t), x[:2], x[2:], u)
        event = det.update(float(t), f_bar) if f_bar is not None else None
        if event is not None:
            obs.apply_jump(event.level - obs.f_hat)
            jumps += 1
        assert np.array_equal(rt.observer.f_hat, obs.f_hat)
        assert np.array_equal(rt.observer.x_hat, obs.x_hat)
    assert jumps == rt.counters['jumps'] == rt.observer.jumps == 1
    assert rt.observer.detection.first_onset == obs.detection.first_onset is not None
    assert rt.observer.f_hat[0] == pytest.approx(18.0, abs=0.5)


def test_a_non_finite_sample_restarts_the_observer_and_its_detection(samples):
    rt = ObserverRuntime(_params())
    t, x, u = samples
    half = 3 * len(t) // 4  # after the step at 1 s and its jump event
    for k in range(half):
        rt.on_sample(float(t[k]), x[k], u[k])
    assert rt.observer.jumps == 1 and rt.observer.f_hat[0] > 15.0
    bad = x[half].copy()
    bad[2] = math.nan
    assert rt.on_sample(float(t[half]), bad, u[half]) == ''
    o = rt.observer
    assert o.resets == 1 and np.all(o.f_hat == 0.0)
    assert np.array_equal(o.x_hat, [bad[0], bad[1], 0.0, 0.0])
    # from the next sample on it integrates again, from scratch: the fault is not a new jump
    # to the detector (its first residual after the restart is a first sample)
    for k in range(half + 1, len(t)):
        rt.on_sample(float(t[k]), x[k], u[k])
    assert rt.counters['samples'] == len(t) and o.resets == 1
    assert np.all(np.isfinite(o.f_hat)) and np.all(np.isfinite(o.x_hat))
    assert rt.detector.alarms == 0


def test_an_observer_that_drops_every_sample_says_why_and_the_fix():
    rt = ObserverRuntime(SPEC.resolve({}))
    x, u = np.zeros(4), np.zeros(2)
    now = 2000.0  # the clock; the samples are a recording's, stamped near 0
    for k in range(ALL_DROPPED_AFTER - 1):
        assert rt.on_sample(0.005 * (k + 1), x, u, now=now).startswith('stamp')
        assert rt.all_dropped() is None  # not yet: a few bad samples are not "every sample"
    rt.on_sample(0.2, x, u, now=now)
    said = rt.all_dropped()
    assert said.startswith(f'every sample so far ({ALL_DROPPED_AFTER}) was dropped: stamp')
    assert 'ftc-replay BAG --diagnose' in said and 'max_stamp_offset' in said
    level, message, _ = rt.health()
    assert level == 2 and message == said
    assert rt.on_sample(now, x, u, now=now) == ''  # one taken: no longer "every sample"
    assert rt.all_dropped() is None and rt.health()[0] < 2
