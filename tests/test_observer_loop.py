"""Fault tolerance on the loop's own diagnosis, end to end: the paper's fault case 3 in its
printed form (18 N m jumps at 50 s and 80 s), PDSMC with the predictor compensating the
certified observer's estimate (jump detection on), td = 0.5 s, 200 Hz, 100 s, measured against
the information limit: the same loop compensating the delayed oracle (the true fault at the
newest delayed sample's time, nothing later).

The 100 s runs are ftc-sim's. That the graph (plant, relay, observer, controller and recorder
as separate processes in lockstep sim time) computes the same numbers to the bit is asserted on
a short run of the same loop through a fault step, observer and jump detection included: the
graph's result is a function of the scenario, so what holds for ftc-sim's holds for it."""
from __future__ import annotations

import json

import numpy as np
import pytest

from ftc_analysis.bagdata import read_run
from ftc_analysis.metrics import (estimation_metrics, fault_jumps, jump_recovery,
                                  tracking_metrics)
from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate
from ftc_common.testing import run_lockstep

SCENARIO = {
    'name': 'own_diagnosis', 'duration': 100.0,
    'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
    'plant': {'fault_case': 3, 'fault_case3_form': 'printed'},
    'network': {'delay': 0.5},
    'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
    'fault_estimate': 'observer', 'observer': {'design': 'certified', 'jump_detection': True},
}


# the same loop through a 13.5 N m step at 3 s (case 1), 8 s: the observer's estimate, its jump
# detection and the compensation all act
GRAPH_SCENARIO = {**SCENARIO, 'name': 'own_diagnosis_step', 'duration': 8.0,
                  'plant': {'fault_case': 1, 'fault_time_shift': -27.0}}


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    return run_lockstep(GRAPH_SCENARIO, tmp_path_factory.mktemp('own_diagnosis')).parent


@pytest.fixture(scope='module')
def own():
    return simulate(from_dict(SCENARIO))


@pytest.fixture(scope='module')
def limit():
    """The delayed oracle's run of the same scenario."""
    return simulate(from_dict({**SCENARIO, 'fault_estimate': 'delayed_oracle'}))


def test_bounded_and_reconverges_after_each_jump_near_the_information_limit(own, limit):
    assert own.diverged_at is None
    jumps = fault_jumps(own.t, own.fault_torque[:, 0])
    mine = jump_recovery(own.t, own.q, own.q_des, jumps)
    ref = jump_recovery(limit.t, limit.q, limit.q_des,
                        fault_jumps(limit.t, limit.fault_torque[:, 0]))
    assert [round(j['t']) for j in mine] == [50, 80] == [round(j['t']) for j in ref]
    for mj, best in zip(mine, ref):
        # measured: re-converged after 2.84 / 2.30 s; peaks 1.007 / 1.012 x the limit's
        assert mj['reconverged_s'] is not None and mj['reconverged_s'] <= 3.0, mj
        assert mj['peak_rad'] <= 1.2 * best['peak_rad'], (mj, best)
    best_rms = tracking_metrics(limit.t, limit.q, limit.q_des)['rms_error']
    own_rms = tracking_metrics(own.t, own.q, own.q_des)['rms_error']
    for o, b in zip(own_rms, best_rms):
        assert o <= 1.5 * b, (own_rms, best_rms)
    est = estimation_metrics(own.extras['estimate_t'], own.extras['estimate_f'][:, 0], own.t,
                             own.fault_torque[:, 0])
    # outside 3 s after the onset and the jumps: 0.024 N m at worst against the truth at the
    # same sample time; the 1 N m threshold is reached 1.43 s into the 0.7 N m/s ramp
    assert est['max_error_after_convergence'] < 0.1
    assert est['detection_delay'] == pytest.approx(1.44, abs=0.05)


def test_the_graph_computes_what_ftc_sim_computes(run):
    sim = simulate(from_dict(GRAPH_SCENARIO))
    data = read_run(run / 'own_diagnosis_step' / 'bag')
    status = json.loads((run / 'own_diagnosis_step' / 'run.json').read_text())
    assert status['plant']['state'] == 'completed', status['plant']
    js = data.get('/joint_states')
    assert np.allclose(js.stamp, sim.t, atol=1e-9)
    assert np.array_equal(js.position[:, :2], sim.q)
    assert np.array_equal(js.effort[:, :2], sim.u)
    est = data.get('/fault_observer/fault_estimate')
    assert np.allclose(est.stamp, sim.extras['estimate_t'], atol=1e-9)
    assert np.array_equal(est.effort[:, 0], sim.extras['estimate_f'][:, 0])
    # the step was estimated: within 1 % of 13.5 N m from 1.5 s after it (measured: 0.003 N m)
    after = est.stamp >= 4.5
    assert np.max(np.abs(est.effort[after, 0] - 13.5)) < 0.135
