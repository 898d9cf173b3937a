"""The real arm through the graph: the plant simulates an arm other than the model the
controller and the observer hold (payload error, a payload taken during the run, joint
friction) and publishes what its sensors read (quantized positions, noisy velocities) on
/joint_states, the truth on /plant/true_joint_states. The graph in lockstep computes what
ftc-sim computes, to the bit, on both topics."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ftc_analysis.bagdata import read_run
from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate
from ftc_common.testing import run_lockstep

SCENARIO = {
    'name': 'real_arm', 'duration': 4.0, 'seed': 11,
    'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
    'plant': {'fault_case': 1, 'fault_time_shift': -28.0,   # 13.5 N m from 2 s
              'arm': {'m1': 1.1, 'm2': 0.9}, 'payload': {'mass': 0.3, 'time': 3.0},
              'friction': {'viscous': [0.5, 0.5], 'coulomb': [1.0, 1.0]},
              'sensors': {'position_resolution': 2 * math.pi / 2 ** 16,
                          'velocity_noise': 0.01}},
    'network': {'delay': 0.2},
    'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
    'fault_estimate': 'observer', 'observer': {'design': 'certified', 'jump_detection': True},
}


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    return run_lockstep(SCENARIO, tmp_path_factory.mktemp('real_arm'))


def test_the_graph_computes_what_ftc_sim_computes_on_the_real_arm(run):
    # the interpreted loop: the graph's own code; the compiled one equals it to the bit
    # (ftc_analysis/test/test_fast_loop.py, the real arm's cases)
    sim = simulate(from_dict(SCENARIO), fast=False)
    measured = sim.extras['measured']
    status = json.loads((run / 'run.json').read_text())
    assert status['plant']['state'] == 'completed', status['plant']
    data = read_run(run / 'bag')
    js, truth = data.get('/joint_states'), data.get('/plant/true_joint_states')
    assert np.allclose(js.stamp, sim.t, atol=1e-9) and np.allclose(truth.stamp, sim.t,
                                                                  atol=1e-9)
    # what the sensors read, and the truth apart
    assert np.array_equal(js.position[:, :2], measured[:, :2])
    assert np.array_equal(js.velocity[:, :2], measured[:, 2:])
    assert np.array_equal(truth.position[:, :2], sim.q)
    assert np.array_equal(truth.velocity[:, :2], sim.dq)
    assert np.array_equal(js.effort[:, :2], sim.u)
    assert data.arm_state() is truth
    est = data.get('/fault_observer/fault_estimate')
    assert np.array_equal(est.effort[:, 0], sim.extras['estimate_f'][:, 0])
    # and the reading is a reading: within half a count of the truth, velocities noisy
    assert np.max(np.abs(js.position[:, :2] - sim.q)) <= math.pi / 2 ** 16 + 1e-12
    assert 0.005 < np.std(js.velocity[:, :2] - sim.dq) < 0.02


# the loop that learns the arm: the observer identifies it and publishes it on
# /fault_observer/model, which the controller's law and predictor take at each tick
LEARNING = {**SCENARIO, 'name': 'real_arm_learning', 'model': {'learn': True},
            'observer': {**SCENARIO['observer'], 'jump_window': 10}}


@pytest.fixture(scope='module')
def learning_run(tmp_path_factory):
    return run_lockstep(LEARNING, tmp_path_factory.mktemp('real_arm_learning'))


def test_the_learning_loop_through_the_graph_is_ftc_sims_to_the_bit(learning_run):
    sim = simulate(from_dict(LEARNING))  # (the compiled loop does not run it)
    status = json.loads((learning_run / 'run.json').read_text())
    assert status['plant']['state'] == 'completed', status['plant']
    data = read_run(learning_run / 'bag')
    truth, model = data.get('/plant/true_joint_states'), data.get('/fault_observer/model')
    assert np.array_equal(truth.position[:, :2], sim.q)
    assert np.array_equal(data.get('/joint_states').effort[:, :2], sim.u)
    # the learned model, sample by sample, and its standard deviations beside it
    assert model is not None and np.array_equal(model.position, sim.extras['theta'])
    assert np.allclose(model.stamp, sim.extras['estimate_t'], atol=1e-9)
    assert model.velocity.shape == model.position.shape and np.all(model.velocity >= 0)
    est = data.get('/fault_observer/fault_estimate')
    assert np.array_equal(est.effort[:, 0], sim.extras['estimate_f'][:, 0])
    # and it learnt: the start is the paper's arm; 1.5 s of motion later, before the fault
    # (2 s), the true one within 5 % (measured: a2 3.7 %, the others 2 %; the fault's step
    # then holds it for 1 s)
    from manip_model import TwoLinkArm
    from manip_model.identification import base_parameters
    assert np.array_equal(model.position[0, :5], base_parameters(TwoLinkArm())[:5])
    before = base_parameters(TwoLinkArm(m1=1.1, m2=0.9))
    k = np.searchsorted(model.stamp, 1.995)
    assert np.all(np.abs(model.position[k, :5] - before[:5]) < 0.05 * before[:5])
    # the steps told apart, the same to the bit as ftc-sim's: the fault's at 2 s, an
    # actuator fault of about its 13.5 N m (measured 12.7: the model is 2 s old); the
    # payload's test at 3 s does not end within the run (a payload told apart as a model
    # change: ftc_analysis/test/test_learning_loop.py, in ftc-sim, whose code this is)
    from ftc_analysis.report import recorded_diagnoses
    steps = recorded_diagnoses(data)
    assert steps == sim.extras['diagnoses']
    assert [d['kind'] for d in steps] == ['fault'], steps
    assert 2.0 < steps[0]['onset'] < 2.1 and abs(steps[0]['size'][0] - 13.5) < 1.5, steps


def test_the_report_holds_the_model_against_the_true_arm(run, learning_run, tmp_path):
    from ftc_analysis.report import build
    from manip_model import TwoLinkArm
    from manip_model.identification import base_parameters
    fixed = build(run, tmp_path / 'fixed')['runs'][0]['model']
    held = base_parameters(TwoLinkArm())[:5]
    for when, m2 in (('start', 0.9), ('end', 1.2)):  # the payload of 0.3 kg from 3 s
        true = base_parameters(TwoLinkArm(m1=1.1, m2=m2))[:5]
        assert fixed[f'relative_error_{when}'] == pytest.approx(
            np.max(np.abs(held - true) / true), rel=1e-12)
    assert not fixed['learnt'] and fixed['within_tolerance_from'] is None
    learnt = build(learning_run, tmp_path / 'learnt')
    m = learnt['runs'][0]['model']
    # learnt to within 5 % before the fault (above), then the payload not followed by the
    # end of this 4 s run (its test has not ended): the report says so, and the fault's step
    assert m['learnt'] and m['relative_error_start'] == pytest.approx(fixed['relative_error_start'])
    assert m['relative_error_end'] > 0.1 and m['within_tolerance_from'] is None
    assert [d['kind'] for d in learnt['runs'][0]['diagnosis']] == ['fault']
    report = (tmp_path / 'learnt' / 'report.md').read_text()
    assert 'The arm model' in report and 'Steps told apart' in report
    assert 'actuator fault' in report
