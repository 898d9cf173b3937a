"""The whole graph in lockstep sim time (ftc-run: plant, relay, observer, controller, recorder as
separate processes), then what is done with its bag: the report, a replay into a fresh
observer, the reference simulation on the same scenario, and a second run."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ftc_analysis.bagdata import cpu_shares, read_run
from ftc_analysis.metrics import tracking_metrics
from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate
from ftc_common.qos import LOSSLESS_QOS
from ftc_common.stamps import stamp_to_ns
from ftc_common.testing import NodeProcess, node_executable, ros_context, spin_until

# lockstep results do not depend on the executor; the events one is 1.6x faster here
LOCKSTEP_ENV = {**os.environ, 'FTC_EXECUTOR': 'events'}

# fault case 1 (13.5 N m from t = 1.5 s: the report's estimation metrics leave out the 3 s
# after it, and the estimates end at 5.5 - td), PDSMC with the predictor, td = 0.5 s, compensating
# with the true fault; the observer estimates beside it
SCENARIO = {
    'name': 'short_case1', 'duration': 5.5,
    'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
    'plant': {'fault_case': 1, 'fault_time_shift': -28.5},
    'network': {'delay': 0.5},
    'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
    'fault_estimate': 'oracle', 'observer': {'gains': 'paper'},
}


def _ftc_run(out: Path, scenario: Path) -> subprocess.CompletedProcess:
    return subprocess.run([node_executable('ftc_bringup', 'ftc-run'), str(scenario), '--out',
                           str(out)], capture_output=True, text=True, env=LOCKSTEP_ENV,
                          timeout=600)


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    """One recorded run (a list: the tests read runs[0]). That a lockstep run is a function of
    the scenario, not of the machine's speed, is asserted by its equality to the reference
    simulation to the bit (below; with the observer in the loop: tests/test_observer_loop.py)."""
    base = tmp_path_factory.mktemp('system')
    scenario = base / 'short_case1.yaml'
    scenario.write_text(yaml.safe_dump(SCENARIO))
    r = _ftc_run(base / 'run0', scenario)
    assert r.returncode == 0, r.stdout + r.stderr
    return [base / 'run0']


def _metrics(run_dir: Path) -> dict:
    return json.loads((run_dir / 'metrics.json').read_text())['runs'][0]


def test_run_is_recorded_and_reported(runs):
    d = runs[0]
    m = _metrics(d)
    assert m['run']['status'] == 'completed' and m['run']['plant_time_s'] == pytest.approx(5.5)
    assert m['health']['lockstep_stalls'] in ('0', 0)
    # every sample of the plant, and in lockstep the relay releases the sample stamped
    # t_k - td at the tick t_k: the delayed topic is the plant's samples up to T - td, by
    # stamp (the recorder's receive times are how busy it was, not the relay)
    assert m['messages']['/joint_states'] == 1100
    bag = read_run(d / 'short_case1' / 'bag')
    sent = np.round(bag.get('/joint_states').stamp * 1e9).astype(np.int64)
    released = np.round(bag.get('/joint_states_delayed').stamp * 1e9).astype(np.int64)
    assert np.array_equal(released, sent[sent <= sent[-1] - 500_000_000])
    # the recorder reads no /clock in lockstep: its log time is the newest /joint_states stamp
    # (clock_topic), so each sample is logged at its own stamp and a delayed one td later (a
    # period less, were it taken before the sample of its tick)
    js = bag.get('/joint_states')
    assert np.allclose(js.log, js.stamp, rtol=0.0, atol=1e-9)
    delay = m['relay_delay']
    assert delay['p50'] == pytest.approx(0.5, abs=1e-9) and delay['min'] >= 0.495 - 1e-9, delay
    assert m['loop']['tick_rate_hz_sim'] == pytest.approx(200.0, rel=1e-6)
    est = m['estimation']
    assert est['true_onset'] == pytest.approx(1.5, abs=0.006)
    assert 0.0 < est['detection_delay'] < 0.5
    assert est['max_error_after_convergence'] < 0.135  # 1 % of the 13.5 N m fault
    assert m['diverged_at'] is None and max(m['tracking']['rms_error']) < 0.5
    assert (d / 'report.md').exists() and 'Table 1' in (d / 'report.md').read_text()
    assert (d / 'figures' / 'fault_short_case1.png').stat().st_size > 10_000
    assert (d / 'figures' / 'tracking_short_case1_joint2.png').stat().st_size > 10_000


def test_every_node_reports_its_cpu_share(runs):
    """Each node's /diagnostics carry its process CPU time and a steady clock: the bag gives
    every node's CPU share, which no process can push past the machine's cores."""
    shares = cpu_shares(read_run(runs[0] / 'short_case1' / 'bag'))
    names = {'manip_plant: physics', 'netdelay_relay: relay', 'fault_observer',
             'ftc_controller', 'ftc_bringup: recorder'}
    assert names <= set(shares), shares
    for name in names:
        assert 0.0 < shares[name] <= os.cpu_count(), (name, shares[name])


def test_graph_agrees_with_the_reference_simulation(runs):
    scn = from_dict(SCENARIO)
    sim = simulate(scn)
    js = read_run(runs[0] / 'short_case1' / 'bag').get('/joint_states')
    assert np.allclose(js.stamp, sim.t, atol=1e-9)
    # the same runtimes on the same grid with the same integer-ns stamps: the same numbers
    assert np.array_equal(js.position[:, :2], sim.q)
    assert np.array_equal(js.velocity[:, :2], sim.dq)
    assert np.array_equal(js.effort[:, :2], sim.u)
    ros = tracking_metrics(js.stamp, js.position[:, :2], sim.q_des)
    ref = tracking_metrics(sim.t, sim.q, sim.q_des)
    for r, s in zip(ros['rms_error'], ref['rms_error']):
        assert r == pytest.approx(s, rel=0.02)


@pytest.mark.parametrize('pacing', [[]], ids=['keep_all'])  # acked: ftc-replay --diagnose
def test_replay_into_a_fresh_observer_reproduces_the_estimate(runs, pacing):
    # x10: every sample must reach the observer although it cannot keep up with the replay
    # (its input history is KEEP_ALL); with acknowledgement pacing the replay waits for it
    run_dir = runs[0] / 'short_case1'
    bag = run_dir / 'bag'
    recorded = read_run(bag).get('/fault_observer/fault_estimate')
    with ros_context() as (ctx, ex), NodeProcess(
            'fault_observer', 'observer_node',
            {'use_sim_time': False, 'max_stamp_offset': 0.0},  # bag stamps on a wall clock
            params_file=str(run_dir / 'params' / 'fault_observer.yaml')) as obs:
        node = Node('probe', context=ctx)
        got = []
        sub = node.create_subscription(JointState, '/fault_observer/fault_estimate', got.append,
                                       LOSSLESS_QOS)
        ex.add_node(node)
        assert spin_until(ex, lambda: sub.get_publisher_count() >= 1, 20.0), obs.output()
        replay = subprocess.Popen(
            [shutil.which('ftc-replay') or node_executable('ftc_bringup', 'ftc-replay'),
             str(bag), '--topics', '/joint_states_delayed', '--rate', '10',
             '--wait-for-subscribers', '1', '--delay', '0.5', *pacing],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        n = len(recorded.stamp)
        assert spin_until(ex, lambda: len(got) >= n, 60.0), (len(got), n, obs.output())
        out, _ = replay.communicate(timeout=30)
        assert replay.returncode == 0, out
    stamps = np.array([stamp_to_ns(m.header.stamp) * 1e-9 for m in got])
    f_hat = np.array([m.effort[0] for m in got])
    assert np.allclose(stamps, recorded.stamp, atol=1e-9)
    # the observer is a function of the sample sequence: the same numbers, not just close
    assert np.max(np.abs(f_hat - recorded.effort[:, 0])) < 1e-9


def _diagnose(bag: Path, out: Path, *args: str) -> tuple[subprocess.CompletedProcess, dict]:
    r = subprocess.run([shutil.which('ftc-replay') or node_executable('ftc_bringup', 'ftc-replay'),
                        str(bag), '--diagnose', '--rate', '10', '--out', str(out), *args],
                       capture_output=True, text=True, timeout=300)
    report = out / 'diagnosis.json'
    return r, json.loads(report.read_text()) if report.exists() else {}


def test_one_command_diagnoses_the_run_again_with_other_parameters(runs, tmp_path):
    """ftc-replay BAG --diagnose at x10 (acknowledgement pacing): a fresh observer answers
    every sample, its estimates equal to the bit those of the same observer re-run here on the
    same samples (lockstep) and, with the run's own parameters, the recorded ones; with another
    Gamma_a, other estimates, still equal to their re-run. A bad --set is refused before
    anything starts, naming the parameter."""
    bag = runs[0] / 'short_case1' / 'bag'
    r, same = _diagnose(bag, tmp_path / 'same')
    assert r.returncode == 0, r.stdout + r.stderr
    assert same['estimates'] == same['samples'] == 1000, same  # 5 s at 200 Hz
    assert same['equal_to_lockstep_rerun'], same['against_lockstep_rerun']
    assert same['against_recorded']['samples'] == same['samples']
    assert max(same['against_recorded']['max']) < 1e-9, same['against_recorded']
    assert same['against_truth']['samples'] == same['samples']  # the run recorded the truth
    assert 'equal, to the bit' in r.stdout and 'Traceback' not in r.stderr
    new = read_run(tmp_path / 'same' / 'bag').get('/fault_observer/fault_estimate')
    assert len(new.stamp) == same['samples']
    r, other = _diagnose(bag, tmp_path / 'other', '--set', 'gamma_a=3.0')
    assert r.returncode == 0, r.stdout + r.stderr
    assert other['estimates'] == other['samples'] and other['equal_to_lockstep_rerun']
    assert max(other['against_recorded']['max']) > 1e-3, other['against_recorded']
    r, _ = _diagnose(bag, tmp_path / 'bad', '--set', 'gamma_a=-1.0')
    assert r.returncode == 2 and 'gamma_a' in r.stderr and len(r.stderr.splitlines()) == 1, \
        r.stderr
    assert not (tmp_path / 'bad').exists()


def test_runner_refuses_what_lockstep_cannot_run(tmp_path):
    scenario = tmp_path / 'jitter.yaml'
    scenario.write_text(yaml.safe_dump({**SCENARIO, 'network': {'delay': 0.5, 'jitter': 0.1}}))
    r = _ftc_run(tmp_path / 'out', scenario)
    assert r.returncode == 2 and 'jitter' in r.stderr and 'Traceback' not in r.stderr
