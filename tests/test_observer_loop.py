"""Fault tolerance on the loop's own diagnosis, end to end (issue 11): plant, relay, observer,
controller (and the recorder) as separate processes in lockstep sim time; the paper's fault
case 3 in its printed form (18 N m jumps at 50 s and 80 s), PDSMC with the predictor
compensating the certified observer's estimate (jump detection on), td = 0.5 s, 200 Hz, 100 s.

Measured against the information limit: the same loop compensating the delayed oracle (the
true fault at the newest delayed sample's time, nothing later), from ftc-sim, which computes
the same numbers as the graph (asserted here to the bit)."""
from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import pytest
import yaml

from ftc_analysis.bagdata import read_run
from ftc_analysis.metrics import fault_jumps, jump_recovery, tracking_metrics
from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate
from ftc_common.testing import node_executable

# lockstep results do not depend on the executor; the events one is 1.6x faster here
LOCKSTEP_ENV = {**os.environ, 'FTC_EXECUTOR': 'events'}

SCENARIO = {
    'name': 'own_diagnosis', 'duration': 100.0,
    'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
    'plant': {'fault_case': 3, 'fault_case3_form': 'printed'},
    'network': {'delay': 0.5},
    'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
    'fault_estimate': 'observer', 'observer': {'design': 'certified', 'jump_detection': True},
}


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    base = tmp_path_factory.mktemp('own_diagnosis')
    scenario = base / 'own_diagnosis.yaml'
    scenario.write_text(yaml.safe_dump(SCENARIO))
    r = subprocess.run([node_executable('ftc_bringup', 'ftc-run'), str(scenario), '--out',
                        str(base / 'out')], capture_output=True, text=True, env=LOCKSTEP_ENV,
                       timeout=1200)
    assert r.returncode == 0, r.stdout + r.stderr
    return base / 'out'


@pytest.fixture(scope='module')
def limit():
    """The delayed oracle's run of the same scenario (reference simulation)."""
    return simulate(from_dict({**SCENARIO, 'fault_estimate': 'delayed_oracle'}))


def test_bounded_and_reconverges_after_each_jump_near_the_information_limit(run, limit):
    m = json.loads((run / 'metrics.json').read_text())['runs'][0]
    assert m['run']['status'] == 'completed', m['run']
    assert m['health']['lockstep_stalls'] in ('0', 0)
    assert m['diverged_at'] is None
    ref = jump_recovery(limit.t, limit.q, limit.q_des,
                        fault_jumps(limit.t, limit.fault_torque[:, 0]))
    assert [round(j['t']) for j in m['jumps']] == [50, 80] == [round(j['t']) for j in ref]
    for own, best in zip(m['jumps'], ref):
        # measured: re-converged after 2.84 / 2.30 s; peaks 1.007 / 1.012 x the limit's
        assert own['reconverged_s'] is not None and own['reconverged_s'] <= 3.0, own
        assert own['peak_rad'] <= 1.2 * best['peak_rad'], (own, best)
    best_rms = tracking_metrics(limit.t, limit.q, limit.q_des)['rms_error']
    for own, best in zip(m['tracking']['rms_error'], best_rms):
        assert own <= 1.5 * best, (m['tracking']['rms_error'], best_rms)
    est = m['estimation']
    # outside 3 s after the onset and the jumps: 0.024 N m at worst against the truth at the
    # same sample time; the 1 N m threshold is reached 1.43 s into the 0.7 N m/s ramp
    assert est['max_error_after_convergence'] < 0.1
    assert est['detection_delay'] == pytest.approx(1.44, abs=0.05)


def test_the_graph_computes_what_ftc_sim_computes(run):
    sim = simulate(from_dict(SCENARIO))
    data = read_run(run / 'own_diagnosis' / 'bag')
    js = data.get('/joint_states')
    assert np.allclose(js.stamp, sim.t, atol=1e-9)
    assert np.array_equal(js.position[:, :2], sim.q)
    est = data.get('/fault_observer/fault')
    assert np.allclose(est.stamp, sim.extras['estimate_t'], atol=1e-9)
    assert np.array_equal(est.effort[:, 0], sim.extras['estimate_f'][:, 0])
