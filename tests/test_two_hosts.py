"""The graph on two hosts: the robot side (plant, and the relay standing for the link) in one
network namespace, the control side (observer, controller, recorder) in another, talking Fast
DDS over a veth pair (a real IP link with its own addresses, multicast discovery and all)
instead of the loopback (ftc_bringup.hosts.TestHosts, ftc-run --hosts).

- lockstep: the same bag to the bit as the graph on one host (the result is a function of the
  scenario, wherever its nodes run);
- the hop: a reliable JointState round trip across the link beside one within a namespace;
- the link cut on the wall clock: the plant's timeout policy engages command_timeout after the
  last command it had (to a physics step, in plant time), both sides see the other's writers
  alive again and samples flow after the link returns, and the loop is back on its trajectory
  by the end of the run. How long each of these took on the wall clock is printed, not
  asserted: it is the machine's load as much as the software (the re-convergence from the
  cut's 3 rad drift took 2.1 s unloaded and 5.7 s beside a CPU hog).

Skips (with the reason) where network namespaces cannot be made: they need root and `ip`."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from ftc_analysis.bagdata import open_bag, read_run
from ftc_analysis.scenario import from_dict
from ftc_bringup.hosts import TestHosts, netns_support
from ftc_bringup.runner import Graph, graph_env
from ftc_bringup.system import node_parameters
from ftc_common.testing import node_executable, stop_process
from manip_model import SinusoidalTrajectory

# the lockstep scenario of tests/test_system_run.py, shorter: fault case 1 (13.5 N m from
# t = 1.5 s), PDSMC with the predictor, td = 0.5 s, compensating the true fault; 2.5 s at 200 Hz
LOCKSTEP_SCENARIO = {
    'name': 'short_case1', 'duration': 2.5,
    'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
    'plant': {'fault_case': 1, 'fault_time_shift': -28.5},
    'network': {'delay': 0.5},
    'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
    'fault_estimate': 'oracle', 'observer': {'gains': 'paper'},
}
# the wall-clock loop of tests/test_fault_injection.py: fault case 1 from plant time 0.5 s,
# PDSMC compensating the certified observer's estimate, 100 Hz, the relay with td = 0
WALL_SCENARIO = {
    'name': 'link_cut', 'duration': 600.0,  # the test stops the graph before
    'rates': {'physics': 1000.0, 'publish': 100.0, 'control': 100.0},
    'plant': {'fault_case': 1, 'fault_time_shift': -29.5},
    'network': {'delay': 0.0},
    'controller': {'type': 'pdsmc', 'delay_compensation': 'none'},
    'fault_estimate': 'observer', 'observer': {'design': 'certified', 'jump_detection': True},
}
ROBOT = ('plant', 'relay')
CONTROL = ('fault_observer', 'ftc_controller', 'recorder')
CONVERGED = 0.05     # [rad]: the loop is back on the trajectory
SETTLE, CUT, AFTER = 8.5, 2.0, 10.0  # [s]: plant time before the cut, the cut, after it
SETTLED = 1.5        # [s] before the cut the loop must have been on its trajectory
ON_TRACK = 1.0       # [s] at the end of the run the loop must be on its trajectory
PINGS = 300


@pytest.fixture
def hosts():
    reason = netns_support()
    if reason is not None:
        pytest.skip(f'two hosts need network namespaces: {reason}')
    with TestHosts() as h:
        yield h


def _placement(h: TestHosts) -> dict[str, str]:
    return {**dict.fromkeys(ROBOT, h.a), **dict.fromkeys(CONTROL, h.b)}


# -- lockstep: the same numbers on one host and on two ------------------------------------------

def _ftc_run(scenario: Path, out: Path, *extra: str) -> float:
    t0 = time.monotonic()
    r = subprocess.run([node_executable('ftc_bringup', 'ftc-run'), str(scenario), '--out',
                        str(out), '--no-report', *extra], capture_output=True, text=True,
                       env={**os.environ, 'FTC_EXECUTOR': 'events'}, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    return time.monotonic() - t0


# what depends on the machine, not on the scenario: the /diagnostics the nodes publish on the
# wall clock, and the log times (receive times on the recorder's sim clock, the last /clock
# tick it heard: see test_system_run.py)
MACHINE_DEPENDENT_TOPICS = {'/diagnostics'}


def _messages(bag: Path) -> dict[str, list[bytes]]:
    """Every recorded message but MACHINE_DEPENDENT_TOPICS', raw CDR, per topic in the order
    recorded (each topic reliable and kept whole: its publication order)."""
    by_topic: dict[str, list[bytes]] = {}
    with open_bag(bag) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic not in MACHINE_DEPENDENT_TOPICS:
                by_topic.setdefault(conn.topic, []).append(bytes(raw))
    return by_topic


def test_lockstep_on_two_hosts_gives_the_same_numbers(tmp_path, hosts):
    """The bags to the byte, message by message, on every topic but /diagnostics (and so
    whatever ftc-report computes from them: its metrics are functions of the bag,
    tests/test_system_run.py)."""
    scenario = tmp_path / 'short_case1.yaml'
    scenario.write_text(yaml.safe_dump(LOCKSTEP_SCENARIO))
    placement = ','.join(f'{n}={h}' for n, h in _placement(hosts).items())
    wall = {'one host': _ftc_run(scenario, tmp_path / 'one'),
            'two hosts': _ftc_run(scenario, tmp_path / 'two', '--hosts', placement)}
    runs = {k: tmp_path / d / 'short_case1' for k, d in (('one host', 'one'),
                                                          ('two hosts', 'two'))}
    msgs = {k: _messages(d / 'bag') for k, d in runs.items()}
    a, b = msgs['one host'], msgs['two hosts']
    assert len(a['/joint_states']) == len(b['/joint_states']) == 500
    assert {'/joint_states', '/joint_states_delayed', '/fault_observer/fault_estimate',
            '/ftc_controller/command_stamped', '/plant/true_fault'} <= set(a)
    assert sorted(a) == sorted(b)
    for topic in a:
        assert len(a[topic]) == len(b[topic]), topic
        assert a[topic] == b[topic], topic
    status = {k: json.loads((d / 'run.json').read_text())['status'] for k, d in runs.items()}
    assert status == {'one host': 'completed', 'two hosts': 'completed'}
    print(f"\nlockstep: {sum(map(len, a.values()))} messages on {len(a)} topics equal to the "
          f"byte on one host and on two; ftc-run {wall['one host']:.1f} s wall on one host, "
          f"{wall['two hosts']:.1f} s on two")


# -- the hop: one reliable message's way, across the link and within a host ---------------------

def _hop(ns_echo: str, ns_ping: str) -> np.ndarray:
    """One-way times [s] (round trip / 2) of PINGS messages from a pinger in `ns_ping` to an
    echo in `ns_echo` and back (tests/_pingpong.py)."""
    script = str(Path(__file__).with_name('_pingpong.py'))
    env = graph_env()
    echo = subprocess.Popen(['ip', 'netns', 'exec', ns_echo, sys.executable, script, 'echo'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=env)
    try:
        ping = subprocess.run(['ip', 'netns', 'exec', ns_ping, sys.executable, script, 'ping',
                               '--count', str(PINGS), '--timeout', '60'],
                              capture_output=True, text=True, env=env, timeout=120)
    finally:
        stop_process(echo)
    assert ping.returncode == 0, ping.stdout + ping.stderr + echo.stderr.read()
    result = json.loads(ping.stdout.strip().splitlines()[-1])
    assert result['received'] == result['sent'] == PINGS, result
    return np.array(result['one_way_s'])


@pytest.mark.wallclock
def test_hops_across_the_link_beside_localhost_all_answered(hosts):
    """Every reliable message crosses the veth and comes back; the latencies are printed
    beside those within one namespace (a figure of the machine, not a claim)."""
    hops = {'within a namespace': _hop(hosts.a, hosts.a),
            'across the veth': _hop(hosts.b, hosts.a)}
    stats = {k: (np.median(v) * 1e3, np.percentile(v, 99) * 1e3) for k, v in hops.items()}
    print('\nhop (round trip / 2, reliable JointState, ' + f'{PINGS} messages): '
          + '; '.join(f'{k}: median {m:.3f} ms, p99 {p:.3f} ms' for k, (m, p) in stats.items()))
    for k, v in hops.items():
        assert v.size == PINGS and np.all(np.isfinite(v)) and np.all(v > 0), k


# -- the link cut on the wall clock -------------------------------------------------------------

def _status(path: Path) -> dict:
    for _ in range(100):
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            time.sleep(0.05)  # not written yet, or caught mid-write
    raise AssertionError(f'{path} unreadable')


def _wait_until(t_wall: float, graph: Graph) -> None:
    while time.time() < t_wall:
        assert not graph.dead(), f'{graph.dead()} exited unasked; see {graph.out / "logs"}'
        time.sleep(0.02)


def _log_times(log: Path, pattern: str) -> list[float]:
    """ROS log times [s] of the lines of `log` that contain `pattern`."""
    out = []
    for line in log.read_text().splitlines():
        parts = line.split('] [')
        if pattern in line and len(parts) > 1:
            try:
                out.append(float(parts[1].split(']')[0]))
            except ValueError:
                continue
    return out


@pytest.mark.wallclock
def test_link_cut_and_restored_on_the_wall_clock(tmp_path, hosts):
    out = tmp_path / 'run'
    scn = from_dict(WALL_SCENARIO)
    params = node_parameters(scn, str(out / 'bag'), 'wall')
    status_file = out / 'plant_status.json'
    params['plant'].update({'run_status_file': str(status_file), 'progress_period': 0.5})
    graph = Graph(out, params, dict(os.environ), hosts=_placement(hosts))
    t_launch = time.monotonic()
    graph.start_all()
    try:
        deadline = time.monotonic() + 60.0
        while not status_file.exists():
            assert time.monotonic() < deadline, 'the plant never started'
            assert not graph.dead(), f'{graph.dead()} exited at start'
            time.sleep(0.1)
        start = _status(status_file)['start_stamp_ns'] * 1e-9  # plant time 0 [s, wall]
        # after the link returns a reliable reader delivers nothing newer until the writer's
        # next heartbeat starts the repair of what the cut lost (the print below says when
        # the samples flowed again); the loop must have settled SETTLED s before the cut
        _wait_until(start + SETTLE, graph)
        t_cut = time.time()
        hosts.cut()
        _wait_until(t_cut + CUT, graph)
        t_restoring = time.time()  # the link may be back before restore() returns (two `ip`
        hosts.restore()            # commands, 0.1 s and more under load)
        t_back = time.time()
        _wait_until(t_back + AFTER, graph)
    finally:
        codes = graph.stop()
    took_wall = time.monotonic() - t_launch
    assert all(c == 0 for c in codes.values()), codes
    plant = _status(status_file)
    assert plant['start_stamp_ns'] * 1e-9 == start  # one plant instance throughout

    # the plant held the arm by its timeout policy during the cut, command_timeout after the
    # last command it had (both in plant time: the policy's own record, exact to a step)
    timeout = graph.params['plant']['command_timeout']
    h = 1.0 / scn['rates']['physics']
    cut_pt, back_pt = t_cut - start, t_back - start  # [s of plant time]
    episodes = [(o, c) for o, c in plant['timeout_episodes'] if cut_pt <= o <= back_pt]
    assert episodes, (cut_pt, plant['timeout_episodes'])
    onset_pt, last_command = episodes[0]
    assert timeout < onset_pt - last_command <= timeout + h + 1e-9, episodes[0]
    onset = onset_pt - cut_pt

    # and the loop is back on its trajectory by the end of the run
    run = read_run(out / 'bag')
    js = run.get('/joint_states')
    stamps = js.stamp + run.origin
    traj = SinusoidalTrajectory()
    q_des = np.array([traj.sample(t)[0] for t in stamps - start])
    error = np.max(np.abs(js.position[:, :2] - q_des), axis=1)
    settled = (stamps > start + SETTLE - SETTLED) & (stamps < t_cut)
    assert np.count_nonzero(settled) > 100 and np.max(error[settled]) < CONVERGED, \
        'the loop had not settled before the cut'
    after = stamps >= t_back
    assert np.count_nonzero(after) > 0.8 * AFTER * scn['rates']['publish'], 'no samples after'
    bad = stamps[after][error[after] >= CONVERGED]
    recovered = 0.0 if bad.size == 0 else bad[-1] - t_back
    during = (stamps >= t_cut) & (stamps < t_back)
    # when the relay's samples reached the control side again (the recorder there): a
    # reliable reader delivers nothing newer until what the cut lost is repaired, which the
    # writer's next heartbeat starts (Fast DDS's default period: 3 s)
    delayed = run.get('/joint_states_delayed')
    received = delayed.log + run.origin
    flowing = np.min(received[received >= t_restoring], initial=np.inf) - t_back

    # what came back when: each side sees the other's writers alive again
    logs = out / 'logs'
    alive = 'a writer is alive again'
    seen = {name: min((t - t_back for t in _log_times(logs / f'{name}.log', alive)
                       if t >= t_restoring), default=float('inf'))
            for name in ('plant', 'ftc_controller')}
    lost = {name: min((t - t_cut for t in _log_times(logs / f'{name}.log', 'stopped asserting')
                       if t_cut <= t < t_back), default=float('inf'))
            for name in ('plant', 'ftc_controller')}
    print(f'\nlink cut at plant time {cut_pt:.2f} s for {CUT:g} s: timeout policy engaged '
          f'{onset * 1e3:.0f} ms after the cut (command_timeout {timeout * 1e3:.0f} ms); '
          f'the peers lost seen after {({k: round(v, 2) for k, v in lost.items()})} s; '
          f'back: writers alive again after {({k: round(v, 2) for k, v in seen.items()})} s, '
          f'samples flowing to the control side after {flowing:.2f} s, '
          f'tracking error below {CONVERGED} rad {recovered:.2f} s after the link returned '
          f'(max during the cut {np.max(error[during], initial=0.0):.3f} rad, '
          f'{np.count_nonzero(during)} samples of it recorded); '
          f'{took_wall:.1f} s wall in all')
    assert all(np.isfinite(v) for v in seen.values()), ('a writer never seen again', seen)
    assert np.isfinite(flowing), 'no sample reached the control side after the link returned'
    on_track = stamps >= stamps[-1] - ON_TRACK
    assert np.max(error[on_track]) < CONVERGED, (
        f'off the trajectory at the end: {np.max(error[on_track]):.3f} rad', recovered)
