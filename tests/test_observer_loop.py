"""The paper's whole scheme end to end (issue 5): plant, relay, observer, controller (and the
recorder) as separate processes in lockstep sim time; fault case 3, PDSMC with the predictor
compensating with the observer's estimate, td = 0.5 s, 100 s.

The continuous (triangle) reading of case 3 is used: the printed profile jumps by 18 N m at
50 s and 80 s, and a delayed-frame estimate cannot know a jump for td; the arm meanwhile
moves by about M^-1 N df td^2 / 2, several rad here, to the divergence limit (the main job
runs both readings and reports that one as diverged)."""
from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import pytest
import yaml

from ftc_analysis.bagdata import read_run
from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate
from ftc_common.testing import node_executable

# lockstep results do not depend on the executor; the events one is 1.6x faster here
LOCKSTEP_ENV = {**os.environ, 'FTC_EXECUTOR': 'events'}

SCENARIO = {
    'name': 'observer_loop', 'duration': 100.0,
    'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
    'plant': {'fault_case': 3, 'fault_case3_form': 'triangle'},
    'network': {'delay': 0.5},
    'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
    'fault_estimate': 'observer', 'observer': {'gains': 'paper'},
}


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    base = tmp_path_factory.mktemp('observer_loop')
    scenario = base / 'observer_loop.yaml'
    scenario.write_text(yaml.safe_dump(SCENARIO))
    r = subprocess.run([node_executable('ftc_bringup', 'ftc-run'), str(scenario), '--out',
                        str(base / 'out')], capture_output=True, text=True, env=LOCKSTEP_ENV,
                       timeout=1200)
    assert r.returncode == 0, r.stdout + r.stderr
    return base / 'out'


def test_estimate_converges_and_the_loop_stays_bounded(run):
    m = json.loads((run / 'metrics.json').read_text())['runs'][0]
    assert m['run']['status'] == 'completed', m['run']
    assert m['health']['lockstep_stalls'] in ('0', 0)
    assert m['diverged_at'] is None
    # reference simulation of the same scenario: 0.073 / 0.056 rad RMS, max 0.88 / 0.39 rad
    assert max(m['tracking']['rms_error']) < 0.15
    assert max(m['tracking']['max_abs_error']) < 1.0
    est = m['estimation']
    # in the delayed frame, against the true fault at the same sample time; 0.7 N m/s ramp
    # up to 21 N m: RMS 0.017 N m, 0.075 N m at worst outside 3 s after the onset
    assert est['rms_error_relative'] < 0.005
    assert est['max_error_after_convergence'] < 0.2
    # the 1 N m threshold is reached 1.43 s into the ramp, then held 0.1 s (less the lag)
    assert est['detection_delay'] == pytest.approx(1.45, abs=0.05)


def test_matches_the_reference_simulation(run):
    sim = simulate(from_dict(SCENARIO))
    data = read_run(run / 'observer_loop' / 'bag')
    js = data.get('/joint_states')
    assert np.allclose(js.stamp, sim.t, atol=1e-9)
    assert np.max(np.abs(js.position[:, :2] - sim.q)) < 0.05
    est = data.get('/fault_observer/fault')
    assert np.allclose(est.stamp, sim.extras['estimate_t'], atol=1e-9)
    assert np.max(np.abs(est.effort[:, 0] - sim.extras['estimate_f'][:, 0])) < 0.05
