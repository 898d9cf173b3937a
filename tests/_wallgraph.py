"""The wall-clock graph of the fault-injection test (tests/test_fault_injection.py) and of its
flood benchmark (bench/flood.py): five real node processes over DDS, started as `ftc-run
--wall-clock` starts them, and one flood of bad messages on each input topic in turn.

The loop: fault case 1 (13.5 N m from plant time 0.5 s on), PDSMC compensating the certified
observer's estimate, 100 Hz, the relay in the path with td = 0."""
from __future__ import annotations

import json
import math
import os
import re
import time
from pathlib import Path

import numpy as np

from ftc_analysis.scenario import from_dict
from ftc_bringup.runner import Graph
from ftc_bringup.system import CONTROL_PATH_NICE, control_path, node_parameters
from manip_model import SinusoidalTrajectory

SCENARIO = {
    'name': 'fault_injection', 'duration': 600.0,  # the test stops the graph before
    'rates': {'physics': 1000.0, 'publish': 100.0, 'control': 100.0},
    'plant': {'fault_case': 1, 'fault_time_shift': -29.5},
    'network': {'delay': 0.0},
    'controller': {'type': 'pdsmc', 'delay_compensation': 'none'},
    'fault_estimate': 'observer', 'observer': {'design': 'certified', 'jump_detection': True},
}


def status(path: Path) -> dict:
    for _ in range(100):
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            time.sleep(0.05)
    raise AssertionError(f'{path} unreadable')


def wait_until(t_wall: float, graph: Graph, allowed_dead=()) -> None:
    while time.time() < t_wall:
        dead = [n for n in graph.dead() if n not in allowed_dead]
        assert not dead, f'{dead} exited unasked; see {graph.out / "logs"}'
        time.sleep(0.02)


def start_graph(out: Path, scenario: dict) -> tuple[Graph, Path, float]:
    """The graph started, the plant's status file and its start [s of wall time]."""
    scn = from_dict(scenario)
    params = node_parameters(scn, str(out / 'bag'), 'wall')
    status_file = out / 'plant_status.json'
    params['plant'].update({'run_status_file': str(status_file), 'progress_period': 0.5})
    # the control path at the priority `ftc-run --wall-clock` gives it (a robot gives its
    # control threads a real-time one): the loop, not the machine's other load, is on trial
    graph = Graph(out, params, dict(os.environ),
                  nice=dict.fromkeys(control_path(scn), CONTROL_PATH_NICE))
    graph.start_all()
    deadline = time.monotonic() + 60.0
    while not status_file.exists():
        assert time.monotonic() < deadline, 'the plant never started'
        assert not graph.dead(), f'{graph.dead()} exited at start'
        time.sleep(0.1)
    return graph, status_file, status(status_file)['start_stamp_ns'] * 1e-9


def log_times(log: Path, pattern: str) -> list[float]:
    """ROS log times [s] of the lines of `log` that contain `pattern`."""
    out = []
    for line in log.read_text().splitlines():
        m = re.match(r'\[\w+\] \[(\d+\.\d+)\]', line)
        if m and pattern in line:
            out.append(float(m.group(1)))
    return out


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
JOINTS = ['joint1', 'joint2']
LOST = 0.5  # [rad]: the loop has lost the trajectory (undisturbed: RMS ~0.01-0.03 rad)


COMMANDS = '/ftc_controller/command_stamped'  # each command with its tick's time


def bag_contents(bag: Path, start_ns: int) -> tuple[np.ndarray, np.ndarray, dict, dict,
                                                    np.ndarray]:
    """(stamps [s], q [rad]) of the plant's own /joint_states in a bag that also holds a
    flood's, the last /diagnostics values per status name, the recorded type of each topic,
    and the tick times [s] of the controller's commands. The plant's samples are told apart by
    their stamps, exactly on its publish grid from its start `start_ns` (integer ns): a flood's
    plausible-looking messages are stamped at wall times (and one stamped 1 s ahead, received
    late by a loaded recorder, looks like a sample in every field)."""
    from rosbags.typesys import Stores, get_typestore

    from ftc_analysis.bagdata import decode_cdr, open_bag
    from ftc_common.stamps import stamp_to_ns
    store = get_typestore(Stores.ROS2_JAZZY)
    period_ns = round(1e9 / SCENARIO['rates']['publish'])
    stamps, q, diagnostics, ticks = [], [], {}, []
    with open_bag(bag) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        conns = [c for c in reader.connections
                 if c.topic in ('/joint_states', '/diagnostics', COMMANDS)]
        for conn, log_ns, raw in reader.messages(connections=conns):
            try:
                m = decode_cdr(store, raw, conn.msgtype)
            except Exception:  # noqa: BLE001 - a flood message rosbags' decoder refuses
                continue
            if conn.topic == COMMANDS:
                ticks.append(stamp_to_ns(m.header.stamp) * 1e-9)
                continue
            if conn.topic == '/diagnostics':
                for st in m.status:
                    diagnostics[st.name] = {kv.key: kv.value for kv in st.values}
                continue
            since = stamp_to_ns(m.header.stamp) - start_ns
            if since >= 0 and since % period_ns == 0 and list(m.name) == JOINTS \
                    and len(m.position) == 2:
                stamps.append((start_ns + since) * 1e-9)
                q.append(m.position)
    return np.array(stamps), np.array(q), diagnostics, types, np.array(ticks)


def flood_run(out: Path, flood: bool, each: float = FLOOD_EACH, qos: str = 'lease') -> dict:
    """One run of the graph under `out`: from FLOOD_START on, `ftc-flood` on each topic of
    FLOOD_ORDER in turn for `each` seconds (`flood`; the flooder's writers' QoS `qos`,
    ftc_bringup.flood), or as long undisturbed; what the nodes
    reported, the flooder's counts and the tracking error of each plant sample (t [s since
    the start])."""
    import subprocess

    from ftc_common.processes import node_executable, set_nice, stop_process
    graph, status_file, start = start_graph(out, SCENARIO)
    sent = None
    try:
        wait_until(start + FLOOD_START, graph)
        if flood:
            # at the control path's priority too: the flood at its full rate against it
            proc = subprocess.run(
                [node_executable('ftc_bringup', 'ftc-flood'), '--rate', '1000', '--seconds',
                 str(each), '--one-at-a-time', '--topics', ','.join(FLOOD_ORDER),
                 '--qos', qos],
                capture_output=True, text=True, preexec_fn=lambda: set_nice(0, CONTROL_PATH_NICE),
                timeout=120)
            assert proc.returncode == 0, proc.stderr
            sent = json.loads(proc.stdout.strip().splitlines()[-1])
        else:  # as long as a flood takes with its start-up
            wait_until(start + FLOOD_START + FLOOD_SETUP + each * FLOOD_TOPICS, graph)
        # the plant may end its run by its safety stop (reported, below); nothing else may end
        wait_until(time.time() + 1.5, graph, allowed_dead=('plant',))
        alive = [n for n in graph.procs if n not in graph.dead()]
        # the controller first: the plant then holds every command it ever sent
        stop_process(graph.procs['ftc_controller'])
        time.sleep(1.0)
    finally:
        codes = graph.stop()
    stamps, q, diagnostics, types, ticks = bag_contents(out / 'bag',
                                                        status(status_file)['start_stamp_ns'])
    traj = SinusoidalTrajectory()
    t = stamps - start
    error = q[:, :2] - np.array([traj.sample(ti)[0] for ti in t])
    return {'codes': codes, 'alive': alive, 'sent': sent, 'plant': status(status_file),
            'diagnostics': diagnostics, 'types': types, 't': t, 'error': error,
            'command_t': ticks - start, 'each': each,
            'start': start, 'origin_log': log_times(out / 'logs' / 'ftc_controller.log',
                                                    'plant time origin')}


def flood_windows(run: dict) -> dict[str, tuple[float, float]]:
    """{topic: (t0, t1) [s since the start]} while each topic of a flooded run was flooded,
    from 0.3 s after its first message (the loop's reaction) to its end."""
    return {topic: (t - run['start'] + 0.3, t - run['start'] + run['each'])
            for topic, t in run['sent']['started'].items()}


def commanded(run: dict, t0: float, t1: float) -> float:
    """The share of the control ticks in [t0, t1) [s since the start] that sent a command:
    the ticks are the control grid's instants in the window, its phase that of the first
    command."""
    t, period = run['command_t'], 1.0 / SCENARIO['rates']['control']
    phase = t[0] % period
    ticks = math.ceil((t1 - phase) / period - 1e-6) - math.ceil((t0 - phase) / period - 1e-6)
    return np.count_nonzero((t >= t0) & (t < t1)) / ticks


def rms(run: dict, t0: float, t1: float, parts: int = 5) -> np.ndarray:
    """Tracking RMS [rad] per joint over [t0, t1): the median of its `parts` equal pieces' RMS.
    A flood that disturbs the loop does so while it lasts, in every piece; one stall of the VM
    (a 100 ms hop seen with a CPU hog, flood or not) fills one piece only, and the RMS of the
    whole window alone would count it against the flood (seen once: 4.4x in one window)."""
    edges = np.linspace(t0, t1, parts + 1)
    pieces = []
    for a, b in zip(edges[:-1], edges[1:]):
        w = (run['t'] >= a) & (run['t'] < b)
        pieces.append(np.sqrt(np.mean(run['error'][w] ** 2, axis=0)) if np.any(w)
                      else np.full(2, np.inf))
    return np.median(pieces, axis=0)


