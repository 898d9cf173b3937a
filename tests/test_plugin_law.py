"""A control law and a fault observer in a package of their own (examples/ftc_example_laws: a
computed-torque law with a compiled torque, the generalized-momentum observer) found by their
entry points: built with colcon into an install space of its own, each runs in the lockstep
graph and in ftc-sim with the same numbers to the bit (the law in ftc-sim's compiled loop,
equal to its interpreted loop), in a campaign beside the paper's; their gains and
parameters are declared and checked like ours, and a law or an observer that raises is
contained (no command, or no estimate, the reason said, nothing dies)."""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from ftc_analysis.bagdata import read_run
from ftc_common.processes import node_executable

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / 'examples' / 'ftc_example_laws'
SCENARIO = {
    'name': 'computed_torque', 'duration': 4.0,
    'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
    'plant': {'fault_case': 1, 'fault_time_shift': -28.0},
    'network': {'delay': 0.2},
    'controller': {'type': 'computed_torque', 'delay_compensation': 'predictor'},
    'fault_estimate': 'observer', 'observer': {'design': 'certified', 'jump_detection': True},
}


@pytest.fixture(scope='module')
def env(tmp_path_factory):
    """The environment of processes that see the example's install space, as
    `source install/setup.bash` of a workspace holding it would set it."""
    base = tmp_path_factory.mktemp('example_ws')
    build = subprocess.run(
        [sys.executable, '-m', 'colcon', '--log-base', str(base / 'log'), 'build',
         '--base-paths', str(EXAMPLE), '--build-base', str(base / 'build'),
         '--install-base', str(base / 'install')],
        capture_output=True, text=True, timeout=300, cwd=base)
    assert build.returncode == 0, build.stdout + build.stderr
    site = next((base / 'install' / 'ftc_example_laws' / 'lib').glob('python*/site-packages'))
    out = {**os.environ, 'FTC_EXECUTOR': 'events'}
    out['PYTHONPATH'] = os.pathsep.join(filter(None, [str(site), out.get('PYTHONPATH')]))
    out['AMENT_PREFIX_PATH'] = os.pathsep.join(filter(None, [
        str(base / 'install' / 'ftc_example_laws'), out.get('AMENT_PREFIX_PATH')]))
    return out


def _run(env, *cmd, timeout=600) -> subprocess.CompletedProcess:
    return subprocess.run(list(cmd), capture_output=True, text=True, env=env, timeout=timeout)


def _ftc_sim(env, *args) -> subprocess.CompletedProcess:
    """ftc-sim (its entry point, ftc_analysis.cli:sim_main) in a process of its own."""
    return _run(env, sys.executable, '-c',
                'import sys; from ftc_analysis.cli import sim_main; sys.exit(sim_main())', *args)


# then, in the same process, the scenario through the compiled loop and through the
# interpreted one: whether the compiled loop ran it (or its refusal), and whether the two agree
_THEN_BOTH_LOOPS = (
    'import sys\nimport numpy as np\nfrom ftc_analysis.cli import sim_main\nrc = sim_main()\n'
    'from ftc_analysis.scenario import load\nfrom ftc_analysis.sim import simulate\n'
    'slow = simulate(load(sys.argv[1]), fast=False)\n'
    'try:\n    fast = simulate(load(sys.argv[1]), fast=True)\n'
    'except ValueError as exc:\n    print(f"compiled: {exc}", file=sys.stderr)\n'
    'else:\n    same = all(np.array_equal(getattr(fast, k), getattr(slow, k)) '
    'for k in ("t", "q", "dq", "u", "f_hat"))\n'
    '    print(f"compiled: ran, same as interpreted: {same}", file=sys.stderr)\n'
    'sys.exit(rc)\n')


def _ftc_sim_many(env, *argvs) -> list[tuple[int, str]]:
    """ftc-sim on each argv in turn, in one process: (exit status, stderr) of each."""
    code = ('import contextlib, io, json, sys\nfrom ftc_analysis.cli import sim_main\n'
            'out = []\nfor argv in json.loads(sys.argv[1]):\n'
            '    sys.argv = ["ftc-sim", *argv]\n    err = io.StringIO()\n'
            '    with contextlib.redirect_stderr(err):\n'
            '        try:\n            rc = sim_main()\n'
            '        except SystemExit as exc:\n            rc = exc.code\n'
            '    out.append([rc, err.getvalue()])\nprint(json.dumps(out))\n')
    r = _run(env, sys.executable, '-c', code, json.dumps([list(a) for a in argvs]))
    assert r.returncode == 0, r.stderr
    return [tuple(x) for x in json.loads(r.stdout.strip().splitlines()[-1])]


def test_the_law_is_found_by_its_entry_point(env):
    code = ('from ftc_controller.registry import CONTROLLERS; '
            'from ftc_controller.params import SPEC; print(CONTROLLERS); '
            "print(SPEC['computed_torque.KP'].default)")
    r = _run(env, sys.executable, '-c', code)
    assert r.returncode == 0, r.stderr
    assert "'computed_torque'" in r.stdout and '[25.0, 25.0]' in r.stdout, r.stdout
    # without the example's install space on the path it is not there, and all else works
    site = env['PYTHONPATH'].split(os.pathsep)[0]
    plain = {**env, 'PYTHONPATH': os.pathsep.join(
        p for p in env['PYTHONPATH'].split(os.pathsep) if p != site)}
    r = _run(plain, sys.executable, '-c', 'from ftc_controller.registry import CONTROLLERS; '
             'print(CONTROLLERS)')
    assert r.returncode == 0 and "('pd_comp', 'pdsmc')" in r.stdout, r.stdout + r.stderr


def test_through_the_graph_and_ftc_sim_to_the_bit(env, tmp_path):
    scenario = tmp_path / 'computed_torque.yaml'
    scenario.write_text(yaml.safe_dump(SCENARIO))
    graph = _run(env, node_executable('ftc_bringup', 'ftc-run'), str(scenario), '--out',
                 str(tmp_path / 'graph'), '--no-report')
    assert graph.returncode == 0, graph.stdout + graph.stderr
    sim = _run(env, sys.executable, '-c', _THEN_BOTH_LOOPS, str(scenario), '--out',
               str(tmp_path / 'sim'))
    assert sim.returncode == 0, sim.stdout + sim.stderr
    # its torque is compiled (ComputedTorque.compiled_torque): ftc-sim took the compiled loop,
    # which gives the interpreted loop's numbers to the bit
    assert 'compiled: ran, same as interpreted: True' in sim.stderr, sim.stderr[-500:]
    ref = np.load(tmp_path / 'sim' / 'timeseries.npz')
    js = read_run(tmp_path / 'graph' / 'computed_torque' / 'bag').get('/joint_states')
    assert np.allclose(js.stamp, ref['t'], atol=1e-9)
    assert np.array_equal(js.position[:, :2], ref['q'])
    assert np.array_equal(js.effort[:, :2], ref['u'])
    assert np.isnan(ref['diverged_at'])
    e = np.abs(ref['q_des'] - ref['q'])
    # the 13.5 N m step at 2 s estimated and compensated: back on the trajectory by the end
    # (measured: 0.075 rad at 3 s, 0.0015 rad at 4 s)
    assert np.max(e) < 1.0 and np.max(e[ref['t'] > 3.8]) < 0.005, np.max(e[ref['t'] > 3.8])


def test_in_a_campaign_beside_the_papers_laws(env, tmp_path):
    campaign = tmp_path / 'laws.yaml'
    campaign.write_text(yaml.safe_dump({
        'name': 'laws', 'scenario': {**SCENARIO, 'duration': 2.0},
        'grid': {'controller.type': ['pdsmc', 'pd_comp', 'computed_torque']}}))
    r = _ftc_sim(env, 'campaign', str(campaign),
             '--out', str(tmp_path / 'out'), '--workers', '1')
    assert r.returncode == 0, r.stdout + r.stderr
    with open(tmp_path / 'out' / 'results.csv') as f:
        rows = list(csv.DictReader(f))
    assert sorted(row['controller.type'] for row in rows) == ['computed_torque', 'pd_comp',
                                                              'pdsmc']
    assert all(row['bounded'] in ('True', 'true', '1') for row in rows), rows


def test_its_gains_are_checked_like_ours(env, tmp_path):
    files = []
    for name, gains in (('KP', {'KP': [1.0, 2.0, 3.0]}), ('Kz', {'Kz': [1.0, 2.0]})):
        scenario = tmp_path / f'bad_{name}.yaml'
        scenario.write_text(yaml.safe_dump({**SCENARIO, 'controller': {
            'type': 'computed_torque', 'gains': gains}}))
        files.append((name, scenario))
    results = _ftc_sim_many(env, *[[str(f)] for _, f in files])
    for (name, _), (rc, err) in zip(files, results):
        assert rc == 2 and f'computed_torque.{name}' in err, err
        assert 'Traceback' not in err


def test_a_law_that_raises_is_contained(env, tmp_path):
    scenario = tmp_path / 'broken.yaml'
    scenario.write_text(yaml.safe_dump({**SCENARIO, 'duration': 1.0, 'controller': {
        'type': 'broken_example', 'delay_compensation': 'predictor'}}))
    r = _run(env, sys.executable, '-c', _THEN_BOTH_LOOPS, str(scenario), '--out',
             str(tmp_path / 'sim'))
    assert r.returncode == 0 and 'Traceback' not in r.stderr, r.stdout + r.stderr
    # a law in Python only: the compiled loop does not run it, and says why
    assert 'compiled: ' in r.stderr and 'no compiled torque' in r.stderr, r.stderr[-500:]
    metrics = json.loads((tmp_path / 'sim' / 'metrics.json').read_text())
    assert metrics, metrics
    ref = np.load(tmp_path / 'sim' / 'timeseries.npz')
    # never a command: the plant held what it applies before any command, all run long
    assert np.all(ref['u'] == ref['u'][0])


# -- an observer of another package ------------------------------------------------------------
OBSERVER_SCENARIO = {**SCENARIO, 'name': 'momentum',
                     'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
                     'observer': {'design': 'momentum'}}
# ftc-sim's estimates (the observer's, at each delayed sample) beside its time series; then the
# compiled loop on the same scenario, its refusal on stderr
_SIM_ESTIMATES = (
    'import sys, numpy as np\nfrom ftc_analysis.scenario import load\n'
    'from ftc_analysis.sim import simulate\nr = simulate(load(sys.argv[1]))\n'
    "np.savez(sys.argv[2], t=r.t, q=r.q, u=r.u, est_t=r.extras['estimate_t'], "
    "est_f=r.extras['estimate_f'])\n"
    'try:\n    simulate(load(sys.argv[1]), fast=True)\n'
    'except ValueError as exc:\n    print(f"compiled: {exc}", file=sys.stderr)\n')


def test_the_observer_is_found_by_its_entry_point(env):
    code = ('from fault_observer.registry import DESIGNS; '
            'from fault_observer.params import SPEC; print(DESIGNS); '
            "print(SPEC['momentum.K'].default, SPEC['momentum.K'].min)")
    r = _run(env, sys.executable, '-c', code)
    assert r.returncode == 0, r.stderr
    assert "'momentum'" in r.stdout and '50.0 0.1' in r.stdout, r.stdout


def test_the_observer_through_the_graph_and_ftc_sim_to_the_bit(env, tmp_path):
    scenario = tmp_path / 'momentum.yaml'
    scenario.write_text(yaml.safe_dump(OBSERVER_SCENARIO))
    graph = _run(env, node_executable('ftc_bringup', 'ftc-run'), str(scenario), '--out',
                 str(tmp_path / 'graph'), '--no-report')
    assert graph.returncode == 0, graph.stdout + graph.stderr
    sim = _run(env, sys.executable, '-c', _SIM_ESTIMATES, str(scenario),
               str(tmp_path / 'sim.npz'))
    assert sim.returncode == 0, sim.stdout + sim.stderr
    assert 'compiled: ' in sim.stderr and "design 'momentum'" in sim.stderr, sim.stderr[-500:]
    ref = np.load(tmp_path / 'sim.npz')
    bag = read_run(tmp_path / 'graph' / 'momentum' / 'bag')
    js, est = bag.get('/joint_states'), bag.get('/fault_observer/fault_estimate')
    assert np.array_equal(js.position[:, :2], ref['q'])
    assert np.array_equal(js.effort[:, :2], ref['u'])
    assert np.allclose(est.stamp, ref['est_t'], atol=1e-9)
    assert np.array_equal(est.effort[:, 0], ref['est_f'][:, 0])
    # the 13.5 N m step at 2 s, estimated by the momentum residual: r' = K (N f - r) with
    # K = 50 1/s settles to 1 % in 0.09 s; allowed 0.5 s and 1 % (the Euler integral's error)
    after = est.stamp >= 2.5
    assert np.count_nonzero(after) > 100
    err = np.max(np.abs(est.effort[after, 0] - 13.5))
    assert err < 0.135, err
    assert np.max(np.abs(est.effort[est.stamp < 1.95, 0])) < 0.135  # no fault, no estimate


def test_the_observer_in_a_campaign_beside_the_papers(env, tmp_path):
    campaign = tmp_path / 'observers.yaml'
    campaign.write_text(yaml.safe_dump({
        'name': 'observers', 'scenario': {**OBSERVER_SCENARIO, 'duration': 3.0},
        'grid': {'observer.design': ['certified', 'momentum'],
                 'observer.momentum.K': [20.0, 50.0]}}))
    r = _ftc_sim(env, 'campaign', str(campaign), '--out', str(tmp_path / 'out'),
                 '--workers', '1')
    assert r.returncode == 0, r.stdout + r.stderr
    with open(tmp_path / 'out' / 'results.csv') as f:
        rows = list(csv.DictReader(f))
    assert sorted(row['observer.design'] for row in rows) == ['certified', 'certified',
                                                              'momentum', 'momentum']
    assert all(row['bounded'] in ('True', 'true', '1') for row in rows), rows


def test_its_parameters_are_checked_like_ours(env, tmp_path):
    argvs, named = [], []
    for i, (observer, name) in enumerate((
            ({'design': 'momentum', 'momentum': {'K': -1.0}}, 'momentum.K'),
            ({'design': 'momentum', 'momentum': {'Kz': 1.0}}, 'momentum.Kz'))):
        scenario = tmp_path / f'bad{i}.yaml'
        scenario.write_text(yaml.safe_dump({**OBSERVER_SCENARIO, 'observer': observer}))
        argvs.append([str(scenario)])
        named.append(name)
    # the same from the command line, on a base file without the design's block
    base = tmp_path / 'base.yaml'
    base.write_text(yaml.safe_dump(OBSERVER_SCENARIO))
    argvs.append([str(base), '--set', 'observer.momentum.K=0.0'])
    named.append('momentum.K')
    for name, (rc, err) in zip(named, _ftc_sim_many(env, *argvs)):
        assert rc == 2 and name in err, err
        assert 'Traceback' not in err


def test_an_observer_that_raises_is_contained(env, tmp_path):
    scenario = tmp_path / 'broken.yaml'
    scenario.write_text(yaml.safe_dump({**OBSERVER_SCENARIO, 'duration': 1.0, 'name': 'broken',
                                        'observer': {'design': 'broken_example'}}))
    graph = _run(env, node_executable('ftc_bringup', 'ftc-run'), str(scenario), '--out',
                 str(tmp_path / 'graph'), '--no-report')
    assert graph.returncode == 0, graph.stdout + graph.stderr
    bag = read_run(tmp_path / 'graph' / 'broken' / 'bag')
    # each sample answered with the estimate held (0: it never had one); the loop ran to the
    # end, and the failure is said with its reason
    est, js = bag.get('/fault_observer/fault_estimate'), bag.get('/joint_states')
    assert js.stamp[-1] == pytest.approx(0.995) and len(est.stamp) == len(js.stamp) - 40
    assert np.all(est.effort[:, 0] == 0.0)
    log = (tmp_path / 'graph' / 'broken' / 'logs' / 'fault_observer.log').read_text()
    assert 'this example observer always fails' in log and 'Traceback' not in log, log[-2000:]


# ftc-sim on the scenario (its compiled loop hands a failing plugin to the interpreted one),
# then the compiled loop's refusal and the interpreted loop's commands, in the same process
_FAILING = (
    'import sys\nimport numpy as np\nfrom ftc_analysis.cli import sim_main\nrc = sim_main()\n'
    'from ftc_analysis.scenario import load\nfrom ftc_analysis.sim import simulate\n'
    'try:\n    simulate(load(sys.argv[1]), fast=True)\n'
    'except ValueError as exc:\n    print(f"compiled: {exc}", file=sys.stderr)\n'
    'r = simulate(load(sys.argv[1]))\nslow = simulate(load(sys.argv[1]), fast=False)\n'
    'same = all(np.array_equal(getattr(r, k), getattr(slow, k)) for k in ("q", "u"))\n'
    'print(f"commands: {len(r.extras[\'commands\'])} of {len(r.t) - 1} ticks, same: {same}", '
    'file=sys.stderr)\nsys.exit(rc)\n')


def test_a_compiled_torque_that_fails_mid_run_is_contained(env, tmp_path):
    """broken_compiled_example raises in its compiled torque once q1 is beyond 0.5 rad (about
    0.3 s in): the compiled loop says so and ftc-sim's run is the interpreted loop's, where
    those ticks give no command, as in the nodes; nothing dies, no traceback."""
    scenario = tmp_path / 'failing.yaml'
    scenario.write_text(yaml.safe_dump({**SCENARIO, 'duration': 2.0, 'name': 'failing',
                                        'controller': {'type': 'broken_compiled_example',
                                                       'delay_compensation': 'predictor'}}))
    r = _run(env, sys.executable, '-c', _FAILING, str(scenario), '--out', str(tmp_path / 'sim'))
    assert r.returncode == 0 and 'Traceback' not in r.stderr, r.stdout + r.stderr[-2000:]
    assert ("compiled: the law 'broken_compiled_example': its compiled torque raised "
            'ValueError in the compiled loop') in r.stderr, r.stderr[-1000:]
    line = next(x for x in r.stderr.splitlines() if x.startswith('commands: '))
    sent, ticks = (int(v) for v in line.split()[1:4:2])
    assert 0 < sent < ticks, line  # commands before q1 passed 0.5 rad, none at some after
    assert line.endswith('same: True'), line
    assert (tmp_path / 'sim' / 'metrics.json').exists()
