"""Fault injection into a running wall-clock graph (five real node processes over DDS): every
node SIGKILLed in turn and started again, as `ftc-run --respawn` does, with what the others
must do about it; and floods of bad messages on every input topic.

The loop: fault case 1 (13.5 N m from plant time 0.5 s on), PDSMC compensating the certified
observer's estimate, 100 Hz, the relay in the path with td = 0. Undisturbed, its tracking
error is below 0.01 rad after 2 s (the reference simulation: 0.008 rad). Not the delayed loop
with the predictor: on the wall clock that one amplifies every stall of this machine (a late
command is a prediction error; see docs/benchmarks.md, the wall-clock graph), and what is measured
here is the recovery from deaths.

Re-convergence is timed from when the restarted node is back, i.e. when the node that reads
it sees its writer alive again: a Python node takes 1.5-4 s here to import and build its
runtime, which the test reports beside it."""
from __future__ import annotations

import pytest

import json
import math
import os
import re
import signal
import time
from pathlib import Path

import numpy as np

from ftc_analysis.bagdata import read_run
from ftc_analysis.scenario import from_dict
from ftc_bringup.bag import recover
from ftc_bringup.runner import Graph
from ftc_bringup.system import CONTROL_PATH_NICE, control_path, node_parameters
from manip_model import SinusoidalTrajectory

pytestmark = pytest.mark.wallclock  # conftest.py: nothing runs beside it

SCENARIO = {
    'name': 'fault_injection', 'duration': 600.0,  # the test stops the graph before
    'rates': {'physics': 1000.0, 'publish': 100.0, 'control': 100.0},
    'plant': {'fault_case': 1, 'fault_time_shift': -29.5},
    'network': {'delay': 0.0},
    'controller': {'type': 'pdsmc', 'delay_compensation': 'none'},
    'fault_estimate': 'observer', 'observer': {'design': 'certified', 'jump_detection': True},
}
CONVERGED = 0.05      # [rad]: the loop is back on the trajectory
RECONVERGE = 5.0      # [s] after a restart
# [s] after the observer's: it starts again from f_hat = 0 while the fault is on, so the
# compensation drops by the fault's size when its first estimate arrives (a take-over without
# that jump is not built yet); re-converged 0.0 s after it unloaded, 6.0 s once under a hog
RECONVERGE_AFTER = {'fault_observer': 8.0}
LIVELINESS = 1.0      # [s]: a death is visible to the others within this
SLACK = 0.02          # [s] beyond command_timeout for the timeout policy to engage


def _status(path: Path) -> dict:
    for _ in range(100):
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            time.sleep(0.05)
    raise AssertionError(f'{path} unreadable')


def _wait_until(t_wall: float, graph: Graph, allowed_dead=()) -> None:
    while time.time() < t_wall:
        dead = [n for n in graph.dead() if n not in allowed_dead]
        assert not dead, f'{dead} exited unasked; see {graph.out / "logs"}'
        time.sleep(0.02)


def _start_graph(out: Path, scenario: dict) -> tuple[Graph, Path, float]:
    scn = from_dict(scenario)
    params = node_parameters(scn, str(out / 'bag'), 'wall')
    status = out / 'plant_status.json'
    params['plant'].update({'run_status_file': str(status), 'progress_period': 0.5})
    # the control path at the priority `ftc-run --wall-clock` gives it (a robot gives its
    # control threads a real-time one): the loop, not the machine's other load, is on trial
    graph = Graph(out, params, dict(os.environ),
                  nice=dict.fromkeys(control_path(scn), CONTROL_PATH_NICE))
    graph.start_all()
    deadline = time.monotonic() + 60.0
    while not status.exists():
        assert time.monotonic() < deadline, 'the plant never started'
        assert not graph.dead(), f'{graph.dead()} exited at start'
        time.sleep(0.1)
    return graph, status, _status(status)['start_stamp_ns'] * 1e-9


def _log_times(log: Path, pattern: str) -> list[float]:
    """ROS log times [s] of the lines of `log` that contain `pattern`."""
    out = []
    for line in log.read_text().splitlines():
        m = re.match(r'\[\w+\] \[(\d+\.\d+)\]', line)
        if m and pattern in line:
            out.append(float(m.group(1)))
    return out


def _first_after(times: list[float], t: float) -> float:
    later = [x for x in times if x >= t]
    return later[0] - t if later else float('inf')


def _tracking_error(bags: list[Path], origins: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """(wall stamps [s], max |q_des - q| [rad]) of every /joint_states in the bags, each sample
    against the trajectory of the plant instance that produced it (the newest origin before
    it)."""
    stamps, q = [], []
    for bag in bags:
        run = read_run(bag)
        js = run.get('/joint_states')
        stamps.append(js.stamp + run.origin)
        q.append(js.position[:, :2])
    stamps, q = np.concatenate(stamps), np.concatenate(q)
    order = np.argsort(stamps)
    stamps, q = stamps[order], q[order]
    origin = np.array(origins)[np.searchsorted(origins, stamps, side='right') - 1]
    traj = SinusoidalTrajectory()
    q_des = np.array([traj.sample(t)[0] for t in stamps - origin])
    return stamps, np.max(np.abs(q - q_des), axis=1)


def _reconverged_after(stamps, error, t0: float, t1: float) -> float:
    """Seconds after t0 from which the error stays below CONVERGED up to t1."""
    window = (stamps >= t0) & (stamps < t1)
    assert np.count_nonzero(window) > 100, f'no samples in [{t0}, {t1})'
    bad = stamps[window][error[window] >= CONVERGED]
    return 0.0 if bad.size == 0 else bad[-1] - t0


def _wait_back(graph: Graph, since: float, log: Path, pattern: str) -> float:
    """The ROS log time [s] of the first line of `log` holding `pattern` after `since`."""
    deadline = time.monotonic() + 30.0
    while not math.isfinite(back := _first_after(_log_times(log, pattern), since)):
        assert time.monotonic() < deadline, f'no {pattern!r} in {log} after {since}'
        _wait_until(time.time() + 0.1, graph)
    return since + back


def test_every_node_killed_and_restarted(tmp_path):
    out = tmp_path / 'run'
    logs = out / 'logs'
    graph, status_file, start = _start_graph(out, SCENARIO)
    alive = 'a writer is alive again'
    # each death once the loop is back from the one before: a node's return (its first
    # message, seen by the node that reads it) takes 1-6 s here, by load
    returns = {'ftc_controller': (logs / 'plant.log', alive),
               'relay': (logs / 'ftc_controller.log', '/joint_states_delayed: ' + alive),
               'fault_observer': (logs / 'ftc_controller.log', 'fault_estimate: ' + alive)}
    kills, restarts, back = {}, {}, {}
    next_kill = start + 5.0
    try:
        for name in ('ftc_controller', 'relay', 'fault_observer', 'recorder', 'plant'):
            _wait_until(next_kill, graph)
            if name == 'plant':
                before = _status(status_file)  # the first plant's record
            kills[name] = time.time()
            graph.kill(name, signal.SIGKILL)
            _wait_until(kills[name] + 0.5, graph, allowed_dead=(name,))
            restarts[name] = time.time()
            graph.restart(name)
            if name in returns:
                back[name] = _wait_back(graph, restarts[name], *returns[name])
                next_kill = back[name] + RECONVERGE_AFTER.get(name, RECONVERGE) + 1.5
            else:  # the recorder: nothing reads it; back when it is started again
                back[name] = restarts[name]
                next_kill = back[name] + RECONVERGE + 1.5
        deadline = time.monotonic() + 30.0
        while (new_start := _status(status_file)['start_stamp_ns'] * 1e-9) == start:
            assert time.monotonic() < deadline, 'the restarted plant never started'
            time.sleep(0.1)
        back['plant'] = new_start
        _wait_until(new_start + RECONVERGE + 2.0, graph)
        assert not graph.dead()
    finally:
        codes = graph.stop()
    assert all(c == 0 for c in codes.values()), codes  # the restarted ones stop cleanly too

    # the controller's death: the plant holds the arm by its timeout policy in time
    episodes = [(start + onset, start + last) for onset, last in before['timeout_episodes']]
    timeout = graph.params['plant']['command_timeout']
    onset = {n: min((o - kills[n] for o, _ in episodes if o >= kills[n]), default=np.inf)
             for n in ('ftc_controller', 'relay')}
    assert onset['ftc_controller'] <= timeout + SLACK, (onset, episodes)
    # the relay's: the controller stops at stale_timeout, then the plant's timeout
    stale = graph.params['ftc_controller']['stale_timeout']
    assert onset['relay'] <= stale + timeout + SLACK, (onset, episodes)

    # every death visible to the node that reads the dead one within LIVELINESS
    lost = 'a writer stopped asserting liveliness'
    seen = {
        'ftc_controller': _first_after(_log_times(logs / 'plant.log', lost), kills['ftc_controller']),
        'relay': _first_after(_log_times(logs / 'ftc_controller.log',
                                         '/joint_states_delayed: ' + lost), kills['relay']),
        'fault_observer': _first_after(_log_times(logs / 'ftc_controller.log',
                                                  'fault_estimate: ' + lost),
                                       kills['fault_observer']),
    }
    assert all(v <= LIVELINESS for v in seen.values()), seen
    assert _log_times(logs / 'ftc_controller.log', 'the fault estimate writer is dead')

    # the SIGKILLed recorder's bag is recoverable up to about its last flush
    bag0, bag1 = out / 'bag', out / 'bag.1'
    rec = recover(bag0)
    assert rec.truncated and rec.messages > 0
    stamps0 = read_run(bag0).get('/joint_states').stamp + read_run(bag0).origin
    assert kills['recorder'] - stamps0[-1] < 2.0, (kills['recorder'], stamps0[-1])

    # the loop re-converges within RECONVERGE of each node's return
    stamps, error = _tracking_error([bag0, bag1], [start, new_start])
    ends = {'ftc_controller': kills['relay'], 'relay': kills['fault_observer'],
            'fault_observer': kills['recorder'], 'recorder': kills['plant'],
            'plant': stamps[-1]}
    took = {n: _reconverged_after(stamps, error, back[n], ends[n]) for n in ends}
    print(f'\ntimeout policy engaged {onset} s after the kill; deaths seen after {seen} s; '
          f'back {({n: round(back[n] - restarts[n], 2) for n in back})} s after the restart; '
          f're-converged {took} s after that; recovered {rec.messages} messages')
    assert all(v <= RECONVERGE_AFTER.get(n, RECONVERGE) for n, v in took.items()), took
    # the loop undisturbed from the observer's return to the recorder's death (no bag holds
    # the samples while it is dead); its return may disturb it: a reader of every topic
    # joining (seen once: 0.12 rad for ~0.5 s as its subscriptions matched), from which the
    # loop re-converges as from any other node's (asserted above)
    assert _reconverged_after(stamps, error, back['fault_observer'] + took['fault_observer'],
                              restarts['recorder']) <= 0.0


# -- floods -----------------------------------------------------------------------------------
# each input topic in turn for FLOOD_EACH s at 1 kHz (all five at once would need more than
# the two cores of this machine for the flood alone); the plant's input first, whose window
# the tracking is asserted on, before the floods that degrade the loop (see the test)
FLOOD_ORDER = ('/ftc_controller/commands', '/plant/origin', '/fault_observer/fault_estimate',
               '/joint_states', '/joint_states_delayed')
# the floods start once the loop has settled: the loop converges within 2 s of the observer's
# first estimate, which comes 1-3 s after the plant's start by load; an unsettled start would
# land in the first window more or less depending on how fast each run's processes came up
FLOOD_START, FLOOD_EACH, FLOOD_TOPICS = 6.0, 3.0, len(FLOOD_ORDER)  # [s of plant time], [s]
FLOOD_SETUP = 6.0  # [s]: the flooder's start before its first message, at most
FLOOD_SECONDS = FLOOD_EACH * FLOOD_TOPICS
JOINTS = ['joint1', 'joint2']
LOST = 0.5  # [rad]: the loop has lost the trajectory (undisturbed: RMS ~0.01-0.03 rad)


def _bag_contents(bag: Path, start_ns: int) -> tuple[np.ndarray, np.ndarray, dict, dict]:
    """(stamps [s], q [rad]) of the plant's own /joint_states in a bag that also holds a
    flood's, the last /diagnostics values per status name, and the recorded type of each topic.
    The plant's samples are told apart by their stamps, exactly on its publish grid from its
    start `start_ns` (integer ns): a flood's plausible-looking messages are stamped at wall times (and one
    stamped 1 s ahead, received late by a loaded recorder, looks like a sample in every
    field)."""
    from rosbags.typesys import Stores, get_typestore

    from ftc_analysis.bagdata import open_bag
    store = get_typestore(Stores.ROS2_JAZZY)
    period_ns = round(1e9 / SCENARIO['rates']['publish'])
    stamps, q, diagnostics = [], [], {}
    with open_bag(bag) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        conns = [c for c in reader.connections if c.topic in ('/joint_states', '/diagnostics')]
        for conn, log_ns, raw in reader.messages(connections=conns):
            try:
                m = store.deserialize_cdr(raw, conn.msgtype)
            except Exception:  # noqa: BLE001 - a flood message rosbags' decoder refuses
                continue
            if conn.topic == '/diagnostics':
                for st in m.status:
                    diagnostics[st.name] = {kv.key: kv.value for kv in st.values}
                continue
            since = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec - start_ns
            if since >= 0 and since % period_ns == 0 and list(m.name) == JOINTS \
                    and len(m.position) == 2:
                stamps.append((start_ns + since) * 1e-9)
                q.append(m.position)
    return np.array(stamps), np.array(q), diagnostics, types


def _flood_run(out: Path, flood: bool) -> dict:
    import subprocess

    from ftc_common.processes import node_executable, set_nice, stop_process
    graph, status_file, start = _start_graph(out, SCENARIO)
    sent = None
    try:
        _wait_until(start + FLOOD_START, graph)
        if flood:
            # at the control path's priority too: the flood at its full rate against it
            proc = subprocess.run(
                [node_executable('ftc_bringup', 'ftc-flood'), '--rate', '1000', '--seconds',
                 str(FLOOD_EACH), '--one-at-a-time', '--topics', ','.join(FLOOD_ORDER)],
                capture_output=True, text=True, preexec_fn=lambda: set_nice(0, CONTROL_PATH_NICE),
                timeout=120)
            assert proc.returncode == 0, proc.stderr
            sent = json.loads(proc.stdout.strip().splitlines()[-1])
        else:  # as long as a flood takes with its start-up
            _wait_until(start + FLOOD_START + FLOOD_SETUP + FLOOD_SECONDS, graph)
        # the plant may end its run by its safety stop (reported, below); nothing else may end
        _wait_until(time.time() + 1.5, graph, allowed_dead=('plant',))
        alive = [n for n in graph.procs if n not in graph.dead()]
        # the controller first: the plant then holds every command it ever sent
        stop_process(graph.procs['ftc_controller'])
        time.sleep(1.0)
    finally:
        codes = graph.stop()
    stamps, q, diagnostics, types = _bag_contents(out / 'bag',
                                                  _status(status_file)['start_stamp_ns'])
    traj = SinusoidalTrajectory()
    t = stamps - start
    error = q[:, :2] - np.array([traj.sample(ti)[0] for ti in t])
    return {'codes': codes, 'alive': alive, 'sent': sent, 'plant': _status(status_file),
            'diagnostics': diagnostics, 'types': types, 't': t, 'error': error,
            'start': start, 'origin_log': _log_times(out / 'logs' / 'ftc_controller.log',
                                                     'plant time origin')}


def _rms(run: dict, t0: float, t1: float, parts: int = 5) -> np.ndarray:
    """Tracking RMS [rad] per joint over [t0, t1): the median of its `parts` equal pieces' RMS.
    A flood that disturbs the loop does so while it lasts, in every piece; one stall of the VM
    (a 100 ms hop seen with a CPU hog, flood or not) fills one piece only, and the RMS of the
    whole window alone would count it against the flood (seen once: 4.4x in one window)."""
    edges = np.linspace(t0, t1, parts + 1)
    rms = []
    for a, b in zip(edges[:-1], edges[1:]):
        w = (run['t'] >= a) & (run['t'] < b)
        rms.append(np.sqrt(np.mean(run['error'][w] ** 2, axis=0)) if np.any(w)
                   else np.full(2, np.inf))
    return np.median(rms, axis=0)


def test_floods_of_bad_messages_on_every_input(tmp_path):
    """Every bad message is dropped and counted, no node dies, every valid command is applied,
    and the loop is not lost while each input topic is flooded; the tracking against the worse
    of two undisturbed runs is printed."""
    # the undisturbed reference is the worse of two runs: two wall-clock runs of this 100 Hz
    # sliding-mode loop differ by up to 2x in tracking RMS here (the timing of every tick
    # differs), uniformly over the run, which one undisturbed run alone would count for or
    # against the flood
    cleans = [_flood_run(tmp_path / f'clean{i}', flood=False) for i in range(2)]
    flooded = _flood_run(tmp_path / 'flood', flood=True)
    sent = flooded['sent']['sent']
    total = {topic: sum(kinds.values()) for topic, kinds in sent.items()}
    rate = {topic: n / flooded['sent']['seconds'][topic] for topic, n in total.items()}
    ctl = flooded['diagnostics']['ftc_controller']
    obs = flooded['diagnostics']['fault_observer']
    plant = flooded['plant']
    windows = {topic: (t - flooded['start'] + 0.3, t - flooded['start'] + FLOOD_EACH)
               for topic, t in flooded['sent']['started'].items()}
    # the undisturbed runs cover every window (the flooder started within FLOOD_SETUP)
    assert all(w[1] <= c['t'][-1] for w in windows.values() for c in cleans), (windows, [
        c['t'][-1] for c in cleans])
    reference = {topic: np.maximum(*(_rms(c, *w) for c in cleans))
                 for topic, w in windows.items()}
    ratio = {topic: (_rms(flooded, *w) / reference[topic]).round(2).tolist()
             for topic, w in windows.items()}
    undisturbed = {topic: [(_rms(c, *w) * 1e3).round(1).tolist() for c in cleans]
                   for topic, w in windows.items()}
    print(f"\nflood: {({k: round(v) for k, v in rate.items()})} msg/s per topic; tracking RMS "
          f"flooded / undisturbed (the worse of two) per flooded topic {ratio} (undisturbed "
          f"{undisturbed} mrad); plant {plant['state']}, rejected "
          f"{plant['commands_rejected']}; controller dropped {ctl['samples_dropped']} samples, "
          f"{ctl['estimates_dropped']} estimates, {ctl['origins_dropped']} origins; observer "
          f"dropped {obs['dropped']}")
    for run in (*cleans, flooded):
        # no node died (a plant that ended its run by the safety stop exits 0 too)
        assert set(run['alive']) >= {'relay', 'fault_observer', 'ftc_controller', 'recorder'}
        assert all(c == 0 for c in run['codes'].values()), run['codes']
        # every command the controller computed was applied (none lost behind the flood)
        c = run['diagnostics']['ftc_controller']
        assert run['plant']['commands_accepted'] == int(c['commands']), (run['plant'], c)
    assert len(rate) == FLOOD_TOPICS and all(r >= 900.0 for r in rate.values()), rate
    # every bad message counted where it arrived
    assert plant['commands_rejected'] == total['/ftc_controller/commands']
    assert int(ctl['estimates_dropped']) == total['/fault_observer/fault_estimate']
    # origins: a latched topic of depth 1 drops what its reader has not taken yet, so fewer
    # arrive than were sent; none was adopted (the origin was announced once and never moved)
    assert 0 < int(ctl['origins_dropped']) <= total['/plant/origin']
    assert len(flooded['origin_log']) == 1, flooded['origin_log']
    # direct and relayed (the relay forwards what is on /joint_states, as a network would)
    assert int(ctl['samples_dropped']) >= total['/joint_states_delayed']
    assert int(obs['dropped']) >= total['/joint_states_delayed']
    # the wrong-typed publishers reached nobody's recording
    assert flooded['types']['/joint_states'] == 'sensor_msgs/msg/JointState'
    # how much each flood disturbs the tracking is a figure (printed above; docs/reliability.md),
    # not a bound: on a quiet machine 1.1-1.25x, with one core kept busy 0.9-1.6x for most
    # floods, but 2.4x and 4.2x for /joint_states (relayed to the controller too) and 16x once
    # for origins. Asserted: the loop is not lost during any flood
    for topic, (a, b) in windows.items():
        w = (flooded['t'] >= a) & (flooded['t'] < b)
        assert np.count_nonzero(w) > 100 and np.max(np.abs(flooded['error'][w])) < LOST, (
            topic, ratio)
