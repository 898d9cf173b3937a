"""The loop that learns the arm (model.learn): the observer identifies the base parameters
beside the fault (manip_model.identification) and the law, the predictor and the observer run
on the learned arm. Held against the fixed nominal model's loop, which a payload error throws
at td = 0.5 s, and against the matched model's (the true arm known from the start): the
limit a learning loop can reach on the same estimator."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate
from manip_model import TwoLinkArm
from manip_model.identification import base_parameters

pytestmark = pytest.mark.slow  # (conftest.py) interpreted runs identified sample by sample

NOISE = {'position_resolution': 2 * math.pi / 2 ** 16, 'velocity_noise': 0.01}
FRICTION = {'viscous': [0.5, 0.5], 'coulomb': [1.0, 1.0]}
# the observer's settings for noisy velocities (docs/real_arm.md): the jump detector's window,
# and a certified design of a lower bandwidth (the estimate's noise goes with its gains)
NOISY = {'jump_window': 10, 'certified_alpha': 5.0, 'certified_bandwidth': 20.0}


def _scenario(duration, plant, model=None, learn=False, observer=None, source='observer'):
    return from_dict({
        'name': 'learning', 'duration': duration,
        'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
        'plant': {'fault_case': 3, 'fault_case3_form': 'printed', **plant},
        'network': {'delay': 0.5}, 'fault_estimate': source,
        'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
        'observer': {'design': 'certified', 'jump_detection': True, **(observer or {})},
        'model': {**(model or {}), 'learn': learn}})


def _rms(run, since=10.0):
    late = run.t >= since
    return np.sqrt(np.mean((run.q_des - run.q)[late] ** 2, axis=0))


def _relative_error(run, true_arm):
    truth = base_parameters(true_arm)
    return np.abs(run.extras['theta'][:, :5] - truth[:5]) / truth[:5]


def test_a_payload_error_the_fixed_model_loses_is_learnt_and_held():
    """m2 20 % below the model's: the fixed model's loop diverges within 10 s (measured
    7.0 s); learning, the loop stays bounded, its RMS from 10 s within 1.1x of the matched
    model's (measured 1.06x / 1.04x), and theta within 2 % from 10 s on."""
    plant = {'arm': {'m2': 0.8}}
    fixed = simulate(_scenario(30.0, plant))
    assert fixed.diverged_at is not None and fixed.diverged_at < 10.0
    learnt = simulate(_scenario(30.0, plant, learn=True))
    matched = simulate(_scenario(30.0, plant, model={'arm': {'m2': 0.8}}))
    assert learnt.diverged_at is None and matched.diverged_at is None
    assert np.all(_rms(learnt) <= 1.1 * _rms(matched)), (_rms(learnt), _rms(matched))
    est_t = learnt.extras['estimate_t']
    rel = _relative_error(learnt, TwoLinkArm(m2=0.8))
    assert rel[est_t >= 10.0].max() < 0.02, rel[-1]


def test_the_real_arm_with_friction_and_noisy_sensors_is_learnt_to_the_matched_loop():
    """m1 -20 %, m2 +30 %, viscous 0.5 N m s/rad and Coulomb 1 N m per joint, 2^16-count
    encoders and 0.01 rad/s velocity noise, case 3 printed (its ramp, its 18 N m jump at 50 s),
    the observer's noise settings: from the nominal frictionless model, the learning loop's
    RMS from 10 s within 1.1x of the matched model's on the same estimator (measured 0.90 /
    1.03) and 1.3x of the matched delayed oracle's (1.06 / 1.13); inertial theta within 2 %
    over [10, 20) s (0.40 % at 10 s) and, under the fault, 3 % (0.70 %); friction within 0.1
    (0.044); two jump alarms, as many as the fault has steps (50 s and its end at 80 s)."""
    plant = {'arm': {'m1': 0.8, 'm2': 1.3}, 'friction': FRICTION, 'sensors': NOISE}
    true_model = {'arm': {'m1': 0.8, 'm2': 1.3}, 'friction': FRICTION}
    learnt = simulate(_scenario(100.0, plant, learn=True, observer=NOISY))
    matched = simulate(_scenario(100.0, plant, model=true_model, observer=NOISY))
    oracle = simulate(_scenario(100.0, plant, model=true_model, source='delayed_oracle'))
    for run in (learnt, matched, oracle):
        assert run.diverged_at is None
    assert np.all(_rms(learnt) <= 1.1 * _rms(matched)), (_rms(learnt), _rms(matched))
    assert np.all(_rms(learnt) <= 1.3 * _rms(oracle)), (_rms(learnt), _rms(oracle))
    true_arm = TwoLinkArm(m1=0.8, m2=1.3, viscous=(0.5, 0.5), coulomb=(1.0, 1.0))
    est_t = learnt.extras['estimate_t']
    rel = _relative_error(learnt, true_arm)
    assert rel[(est_t >= 10.0) & (est_t < 20.0)].max() < 0.02, rel[est_t < 20.0][-1]
    # under the fault (from 20 s), a2 = m2 l2^2 wanders: its filtered column is nearly the
    # fault's (measured: up to 0.70 %)
    assert rel[est_t >= 20.0].max() < 0.03
    friction = learnt.extras['theta'][est_t >= 10.0, 5:]
    assert np.all(np.abs(friction - base_parameters(true_arm)[5:]) < 0.1)
    # two alarms: case 3's jump at 50 s and its end at 80 s (the ramps are the observer's
    # to follow; the learning's first second, held, raises none)
    assert learnt.extras['jumps'] == 2
    f = learnt.extras['estimate_f'][:, 0]
    after = (est_t > 50.1) & (est_t < 50.5)
    assert np.all(np.abs(f[after] - (3.0 - 0.7 * (est_t[after] - 50.0))) < 1.5)
    # and each step told apart as the actuator's, sized: -18 N m at 50 s, +18 at 80 s (the
    # fitted step at its first sample; the ramp on either side goes to the fitted slope)
    steps = [(d['kind'], d['onset'], d['size'][0]) for d in learnt.extras['diagnoses']]
    assert [k for k, _, _ in steps] == ['fault', 'fault'], steps
    for (_, onset, size), (when, jump) in zip(steps, ((50.0, -18.0), (80.0, 18.0))):
        assert when < onset < when + 0.1 and abs(size - jump) < 0.1 * abs(jump), steps


def test_a_payload_taken_is_a_model_change_and_an_actuator_step_a_fault():
    """The real arm as above (noise, friction, payload error), learning; a payload of +50 %
    on m2 taken at 15 s, then case 3's 18 N m jump (at 25 s here): the payload is reported
    as a model change of its mass within 2 s of it (measured: 1.15 s after, 2.0 % off), and
    the model then holds the loaded arm; the jump is reported as an actuator fault, and its
    alarm moved the estimate within 0.1 s."""
    plant = {'arm': {'m1': 0.8, 'm2': 1.3}, 'friction': FRICTION, 'sensors': NOISE,
             'payload': {'mass': 0.65, 'time': 15.0}, 'fault_time_shift': -25.0}
    run = simulate(_scenario(27.0, plant, learn=True, observer=NOISY))
    assert run.diverged_at is None
    steps = run.extras['diagnoses']
    assert [d['kind'] for d in steps] == ['model', 'fault'], steps
    model, fault = steps
    assert 15.0 < model['onset'] and model['decided'] <= 17.0, model
    assert abs(model['size'][0] - 0.65) < 0.05 * 0.65, model
    assert 25.0 < fault['onset'] < 25.1 and abs(fault['size'][0] + 18.0) < 1.8, fault
    # the model after the change: the loaded arm's base parameters within 3 %, the bound the
    # test above holds the unloaded arm to under case 3 (measured 1.2 %)
    est_t = run.extras['estimate_t']
    loaded = TwoLinkArm(m1=0.8, m2=1.95, viscous=(0.5, 0.5), coulomb=(1.0, 1.0))
    rel = _relative_error(run, loaded)
    assert rel[(est_t > model['decided']) & (est_t < 25.0)].max() < 0.03
    # the jump's alarm put the estimate at the new level within 0.1 s (on average over the
    # next 0.2 s: the noise moves it by a few N m from sample to sample)
    f = run.extras['estimate_f'][:, 0]
    jumped = (est_t > 25.1) & (est_t < 25.3)
    assert abs(np.mean(f[jumped] - (3.0 - 0.7 * (est_t[jumped] - 25.0)))) < 1.0


def test_no_fault_the_learnt_loops_estimate_stays_below_0_2_n_m_on_the_noisy_arm():
    """No fault, the real arm (payload error, friction, 0.01 rad/s velocity noise), learning,
    the observer's noise settings: no jump alarm, no diagnosis, and |f_hat| below 0.2 N m
    once learnt (from 10 s to 120 s; measured: 0.103 N m at most over 300 s, but over 1000 s
    0.1 % of the estimates above 0.2, up to 0.33 N m, where joint 2 oscillates about a
    reversal: docs/real_arm.md). The Coulomb friction's sign at each reversal is within the
    noise: the model's friction at the measured velocity would give peaks of 0.31 N m there
    (at 99.5 s, measured); the observer takes it at its estimate's velocity."""
    plant = {'arm': {'m1': 0.8, 'm2': 1.3}, 'friction': FRICTION, 'sensors': NOISE,
             'fault_case': 0}
    run = simulate(_scenario(120.0, plant, learn=True, observer=NOISY))
    assert run.diverged_at is None
    assert run.extras['jumps'] == 0 and run.extras['diagnoses'] == []
    t, f = run.extras['estimate_t'], run.extras['estimate_f'][:, 0]
    assert np.max(np.abs(f[t >= 10.0])) < 0.2, np.max(np.abs(f[t >= 10.0]))
