"""What one lockstep cycle costs at 200 Hz, node by node and stage by stage, beside the floor
measured in the same run: the same ring of hops as bare rclpy pass-throughs.

    python bench/lockstep.py [--seconds 20] [--profile] [--floor-variants] [--native]

The graph: one `ftc-run` of the paper's pdsmc_td05_predictor scenario (fault case 3, PDSMC +
predictor at td = 0.5 s on the certified observer's estimate, 200 Hz samples and control) for
--seconds of plant time, --no-report, from the install space. The window runs from the plant's
first progress line to its last one before the end (t = 2 .. 18 s of a 20 s run), leaving out
start-up, discovery and shutdown: cycle = wall time / lockstep rounds in it; the CPU of each
node over it from /proc/<pid>/task/*/schedstat: the Python main thread, Fast DDS's dds.*
threads, others, and the time its threads were runnable but waiting for a core (runq).

The floors, in the same invocation, on the same executor (FTC_EXECUTOR) and the same number
of cycles: bare rclpy processes ping-ponging JointState in lockstep like the real cycle: plant
stand-in -> relay stand-in -> observer and controller stand-ins; observer -> controller (the
estimate); controller -> plant (the command), which then publishes the next sample. 'raw' and
'typed': that ring alone (five hops, four publications, five takes), as serialized bytes (the
pass-through of bench/_passthrough.py) and as JointState objects. 'same': every message the
graph carries at a tick, with no work done on it (/clock to the controller's ROS clock,
ready(k), the true fault, a recorder stand-in taking what the recorder takes), typed where
the nodes are. 'previous': the same for the tick before its cuts (/clock to four readers, the
estimate on three topics, the command on Float64MultiArray too): the message-level saving,
measured beside it. --floor-variants: 'same' without /clock, without the true fault, without
the recorder, and without all three (what each would still save, at the message level).

--profile: the stage table, from a second graph run with a tracer and py-spy. The tracer is a
sitecustomize module written under /tmp and put on PYTHONPATH for that run only (nothing in
the repository changes): it wraps every subscription callback, timer callback and
Publisher.publish of the nodes with the main thread's CPU clock (time.thread_time_ns) and
reports its sums on SIGUSR1, at the same progress lines. Stages of the main thread:
  spin+take  from the end of one callback to the start of the next data callback: spin_once
             (wake-up, rcl take, CDR deserialize and the Python message objects, dispatch)
             and the spin loop around it (the floors' raw vs typed takes tell the parts)
  take(py)   the callbacks' own reading of the message (parse_joint_state, getters)
  compute    the runtimes and the math (manip_model, */runtime.py, observer, laws,
             predictor, delay line; the recorder's bag writer)
  build      building the outgoing messages in the node code
  publish    Publisher.publish: to C, serialize, Fast DDS's write and its shared-memory push
             to every reader
  /clock     rclpy's TimeSource taking /clock into the ROS clock (use_sim_time), spin_once
             before it included
  timers     diagnostics, lockstep join repeats, the controller's stall check, the plant's
             origin, the recorder's discovery and flush: callbacks, their publications and
             spin_once before them
  glue       the rest of the callbacks' own code (stamps, guards, bookkeeping)
  rest       the main thread's CPU outside all of these
take(py) / compute / build / glue split the callbacks' own time (the tracer's) in the shares
of `py-spy record --nonblocking -r 200 -f raw` samples inside them, attached to every node
over the same window (no pauses). The traced run's own cycle and CPU are printed beside it:
tracer and profiler cost a little. The floors are traced too (per take, per publication).
--native: a further run with `py-spy record --native -r 50` on every node for
--native-seconds (C++ frames: rcl, rmw, Fast DDS, the type support; it pauses the process at
every sample, tens of ms in the observer, so it slows the graph and is kept out of the
figures), and the same for the floors.
Raw profiles, flame graphs (SVG), top functions by self and inclusive time, the traces and
result.json go to a directory under /tmp (printed at the end).

Figures only; nothing is asserted. The machine has two cores shared with whatever else runs:
run it twice.
"""
from __future__ import annotations

import argparse
import ast
import collections
import importlib.util
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from _common import stats_ms  # noqa: E402

SCENARIO = '02_pdsmc_td05_predictor.yaml'
NODE_EXES = {'plant_node': 'plant', 'relay_node': 'relay', 'observer_node': 'observer',
             'controller_node': 'controller', 'recorder_node': 'recorder'}
NODES = ('plant', 'relay', 'observer', 'controller', 'recorder')
RING = ('plant', 'relay', 'observer', 'controller')
STAGES = ('take', 'compute', 'build', 'publish', 'executor', '/clock', 'timers', 'glue')
# the stage table (--profile): the tracer's, with the callbacks' own time split by py-spy
TSTAGES = ('spin+take', 'take(py)', 'compute', 'build', 'publish', '/clock', 'timers', 'glue',
           'rest')

# the floor's topics (its own names: the floor never meets a graph on the same domain)
F_STATE, F_DELAYED = '/bench_lockstep/joint_states', '/bench_lockstep/joint_states_delayed'
F_ESTIMATE, F_COMMAND = '/bench_lockstep/fault_estimate', '/bench_lockstep/command_stamped'
PROFILE_RATE = 50  # py-spy --native samples a second (see profile_all)
FLOOR_SETTLE = 1.0  # s after the ring is connected (the writers' side of discovery)


# -- /proc --------------------------------------------------------------------------------
def thread_cpu(pid: int) -> dict[str, float]:
    """CPU seconds of a process split by thread: 'main' (the Python thread), 'dds' (Fast
    DDS's dds.* threads), 'other'; and 'runq', the seconds its threads were runnable but
    waiting for a core. From /proc/<pid>/task/<tid>/schedstat (ns); threads that ended take
    their time with them."""
    out = {'main': 0.0, 'dds': 0.0, 'other': 0.0, 'runq': 0.0}
    try:
        tids = os.listdir(f'/proc/{pid}/task')
    except FileNotFoundError:
        return out
    for tid in tids:
        try:
            with open(f'/proc/{pid}/task/{tid}/comm') as f:
                comm = f.read().strip()
            with open(f'/proc/{pid}/task/{tid}/schedstat') as f:
                run_ns, wait_ns = (int(v) for v in f.read().split()[:2])
        except (FileNotFoundError, ProcessLookupError):
            continue
        key = 'main' if int(tid) == pid else 'dds' if comm.startswith('dds.') else 'other'
        out[key] += run_ns * 1e-9
        out['runq'] += wait_ns * 1e-9
    return out


def children(pid: int) -> list[int]:
    pids = []
    for task in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{task}/children') as f:
                pids += [int(p) for p in f.read().split()]
        except FileNotFoundError:
            pass
    return pids


def cmdline(pid: int) -> list[str]:
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            return [a.decode() for a in f.read().split(b'\0') if a]
    except FileNotFoundError:
        return []


def node_pids(parent: int) -> dict[str, int]:
    found = {}
    for pid in children(parent):
        args = cmdline(pid)
        for a in args[:2]:
            name = NODE_EXES.get(os.path.basename(a))
            if name:
                found[name] = pid
    return found


def cpu_of(pids: dict[str, int]) -> dict[str, dict[str, float]]:
    return {name: thread_cpu(pid) for name, pid in pids.items()}


def cpu_diff(a: dict, b: dict) -> dict:
    return {n: {k: max(0.0, b[n][k] - a[n][k]) for k in a[n]} for n in a}  # (ended threads)


# -- py-spy -------------------------------------------------------------------------------
def py_spy() -> str | None:
    return shutil.which('py-spy') or next(
        (p for p in [os.path.join(os.path.dirname(sys.executable), 'py-spy')]
         if os.path.exists(p)), None)


def profile_all(pids: dict[str, int], outdir: Path, seconds: int) -> None:
    """`py-spy record --native` on every process at once for `seconds`. A native sample
    pauses the process (tens of ms for the observer, with its many libraries): at 200 Hz that
    saturates it, at 50 Hz it runs free between samples."""
    outdir.mkdir(parents=True, exist_ok=True)
    spies = []
    for name, pid in pids.items():
        log = open(outdir / f'{name}.log', 'w')
        spies.append((subprocess.Popen(
            [py_spy(), 'record', '--native', '-r', str(PROFILE_RATE), '-d', str(seconds),
             '-f', 'raw', '-o', str(outdir / f'{name}.raw'), '-p', str(pid)],
            stdout=log, stderr=subprocess.STDOUT), log))
    for proc, log in spies:
        try:
            proc.wait(seconds + 60)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGINT)
            proc.wait(30)
        log.close()


# -- the tracer (--profile) ---------------------------------------------------------------
# Written to <work>/trace/sitecustomize.py and put first on PYTHONPATH for the traced run
# only: in the nodes (and the floor's processes) it wraps every subscription callback, timer
# callback and Publisher.publish with the main thread's CPU clock (time.thread_time_ns), and
# writes what it has summed on SIGUSR1. Per key: [calls, CPU ns], where
#   'callback <topic> [<type>] <function>'  the callback itself, without the publications and
#                                           callbacks nested in it
#   'pre callback ...' / 'pre timer ...'    the main thread's CPU from the end of the previous
#                                           callback to the start of this one: spin_once
#                                           (wake-up, rcl take, deserialization, dispatch) and
#                                           the spin loop around it
#   'publish <topic>'                       Publisher.publish (to C, serialize, DDS write)
#   'timer <function>', 'publish(timer) <topic>'
TRACER = r'''
import os
import sys

_DIR = os.environ.get('BENCH_LOCKSTEP_TRACE')
_EXES = {'plant_node', 'relay_node', 'observer_node', 'controller_node', 'recorder_node',
         '_passthrough.py'}
_ME = os.path.basename(sys.argv[0]) if sys.argv else ''
if _DIR and (_ME in _EXES or (_ME == 'lockstep.py' and '--role' in sys.argv)):
    import json
    import signal
    import threading
    import time

    import rclpy.node
    import rclpy.publisher

    _now = time.thread_time_ns
    _main = threading.get_ident()
    _stats = {}
    _frames = [0]
    _state = {'last': None, 'timers': 0, 'seq': 0}

    def _acc(key, ns):
        s = _stats.get(key)
        if s is None:
            s = _stats[key] = [0, 0]
        s[0] += 1
        s[1] += ns

    def _wrap(kind, key, fn):
        def traced(*args):
            if threading.get_ident() != _main:
                return fn(*args)
            t0 = _now()
            top = len(_frames) == 1
            if top and _state['last'] is not None:
                _acc(f'pre {kind} {key}', t0 - _state['last'])
            _frames.append(0)
            _state['timers'] += kind == 'timer'
            try:
                return fn(*args)
            finally:
                _state['timers'] -= kind == 'timer'
                inner = _frames.pop()
                t1 = _now()
                _acc(f'{kind} {key}', t1 - t0 - inner)
                _frames[-1] += t1 - t0
                if top:
                    _state['last'] = t1
        return traced

    def _name(fn):
        return getattr(fn, '__qualname__', type(fn).__name__)

    _publish = rclpy.publisher.Publisher.publish

    def publish(self, msg):
        if threading.get_ident() != _main:
            return _publish(self, msg)
        t0 = _now()
        try:
            return _publish(self, msg)
        finally:
            dt = _now() - t0
            _acc(('publish(timer) ' if _state['timers'] else 'publish ') + self.topic_name, dt)
            _frames[-1] += dt

    _create_subscription = rclpy.node.Node.create_subscription

    def create_subscription(self, msg_type, topic, callback, *args, **kwargs):
        try:
            topic = self.resolve_topic_name(topic)
        except Exception:
            pass
        tag = ('raw ' if kwargs.get('raw') else '') + msg_type.__name__
        return _create_subscription(self, msg_type, topic, _wrap(
            'callback', f'{topic} [{tag}] {_name(callback)}', callback), *args, **kwargs)

    _create_timer = rclpy.node.Node.create_timer

    def create_timer(self, period, callback, *args, **kwargs):
        return _create_timer(self, period, _wrap('timer', _name(callback), callback),
                             *args, **kwargs)

    def _dump(signum, frame):
        _state['seq'] += 1
        path = os.path.join(_DIR, f'{os.getpid()}.json')
        with open(path + '.tmp', 'w') as f:
            json.dump({'seq': _state['seq'], 'thread_ns': _now(), 'stats': _stats}, f)
        os.replace(path + '.tmp', path)

    rclpy.publisher.Publisher.publish = publish
    rclpy.node.Node.create_subscription = create_subscription
    rclpy.node.Node.create_timer = create_timer
    signal.signal(signal.SIGUSR1, _dump)
'''


class Tracer:
    """The traced processes' sums, read by SIGUSR1 (see TRACER)."""

    def __init__(self, work: Path) -> None:
        self.dir = work / 'trace'
        self.dir.mkdir(parents=True, exist_ok=True)
        (self.dir / 'sitecustomize.py').write_text(TRACER)

    def env(self) -> dict:
        env = dict(os.environ)
        env['PYTHONPATH'] = f"{self.dir}{os.pathsep}{env.get('PYTHONPATH', '')}"
        env['BENCH_LOCKSTEP_TRACE'] = str(self.dir)
        return env

    def read(self, pids: dict[str, int], timeout: float = 2.0) -> dict[str, dict]:
        """{name: {key: [calls, ns]}} now (each process answers within a spin_once)."""
        before = {n: (read_json(self.dir / f'{p}.json') or {}).get('seq', 0)
                  for n, p in pids.items()}
        for p in pids.values():
            try:
                os.kill(p, signal.SIGUSR1)
            except ProcessLookupError:
                pass
        out, deadline = {}, time.monotonic() + timeout
        while len(out) < len(pids) and time.monotonic() < deadline:
            for n, p in pids.items():
                d = read_json(self.dir / f'{p}.json')
                if n not in out and d and d['seq'] > before[n]:
                    out[n] = d['stats']
            time.sleep(0.002)
        return out


def trace_diff(a: dict, b: dict) -> dict[str, dict[str, list]]:
    out = {}
    for n in b:
        out[n] = {}
        for k, (calls, ns) in b[n].items():
            c0, n0 = a.get(n, {}).get(k, (0, 0))
            if calls > c0:
                out[n][k] = [calls - c0, ns - n0]
    return out


def trace_stages(tr: dict[str, list], cycles: int, main_ms: float) -> dict[str, float]:
    """ms per cycle: 'spin+take' (spin_once before the data callbacks), 'callbacks' (their
    own code), 'publish', '/clock' (rclpy's TimeSource: its callback and spin_once before it),
    'timers' (their callbacks, publications and spin_once before them), 'rest' (the main
    thread's CPU left: after the last callback, the spin loop's idle turns)."""
    st = collections.Counter()
    for key, (_, ns) in tr.items():
        ms = 1e-6 * ns / cycles
        kind = key.split(' ', 1)[0]
        clock = 'TimeSource.clock_callback' in key
        if kind in ('timer', 'publish(timer)') or key.startswith('pre timer'):
            st['timers'] += ms
        elif clock:
            st['/clock'] += ms
        elif kind == 'pre':
            st['spin+take'] += ms
        elif kind == 'callback':
            st['callbacks'] += ms
        elif kind == 'publish':
            st['publish'] += ms
    st['rest'] = main_ms - sum(st.values())
    return dict(st)


# -- the graph ----------------------------------------------------------------------------
def scenario_file() -> Path:
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory('ftc_bringup'), 'scenarios', 'paper', SCENARIO)


def read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def start_graph(seconds: float, out: Path, env: dict | None = None):
    import yaml
    scn = scenario_file()
    name = yaml.safe_load(scn.read_text())['name']
    log = open(out.with_suffix('.log'), 'w')
    proc = subprocess.Popen(['ftc-run', str(scn), '--set', f'duration={seconds:g}',
                             '--no-report', '--out', str(out)], stdout=log,
                            stderr=subprocess.STDOUT, env=env)
    return proc, log, out / name


def stop_graph(proc, log) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)  # ftc-run stops its graph and closes the bag
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            proc.kill()
    log.close()


class Spies:
    """`py-spy record --nonblocking -r 200 -f raw` on every process until stop() (SIGINT:
    it then writes): no pauses, so the graph runs as it would."""

    def __init__(self, pids: dict[str, int], outdir: Path) -> None:
        outdir.mkdir(parents=True, exist_ok=True)
        self.procs = [subprocess.Popen(
            [py_spy(), 'record', '--nonblocking', '-r', '200', '-f', 'raw',
             '-o', str(outdir / f'{name}.raw'), '-p', str(pid)], stdout=subprocess.DEVNULL,
            stderr=open(outdir / f'{name}.log', 'w')) for name, pid in pids.items()]

    def stop(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in self.procs:
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()


def run_graph(seconds: float, out: Path, tracer: Tracer | None = None,
              spy_dir: Path | None = None) -> dict:
    """One ftc-run; CPU and wall over the plant's progress lines (first .. last before the
    end); with a tracer, its sums over the same window, and with spy_dir, py-spy
    (nonblocking) over it."""
    proc, log, run_dir = start_graph(seconds, out, tracer.env() if tracer else None)
    last_progress = seconds - max(seconds / 10.0, 1.0)  # ftc-run's progress period
    pids: dict[str, int] = {}
    snaps, seen, traces, spies = [], None, [], None
    try:
        while proc.poll() is None:
            if len(pids) < len(NODES):
                pids = node_pids(proc.pid)
            st = read_json(run_dir / 'plant_status.json')
            if st and st.get('plant_time_s') != seen and len(pids) == len(NODES):
                seen = st['plant_time_s']
                if st['state'] == 'running':
                    snaps.append((time.monotonic(), st, cpu_of(pids)))
                    first, last = len(snaps) == 1, seen >= last_progress - 1e-6
                    if tracer is not None and (first or last):
                        traces.append(tracer.read(pids))
                    if spy_dir is not None and first:
                        spies = Spies(pids, spy_dir)
                    if spies is not None and last:
                        spies.stop()
            time.sleep(0.005)
    finally:
        if spies is not None:
            spies.stop()
        stop_graph(proc, log)
    run = read_json(run_dir / 'run.json') or {}
    if len(snaps) < 2:
        return {'error': f"no window (status {run.get('status')}; see {out.with_suffix('.log')})"}
    (w0, s0, c0), (w1, s1, c1) = snaps[0], snaps[-1]
    return {'scenario': run_dir.name, 'status': run.get('status'), 'cycles':
            s1['lockstep_rounds'] - s0['lockstep_rounds'], 'wall_s': w1 - w0,
            't0': s0['plant_time_s'], 't1': s1['plant_time_s'], 'cpu': cpu_diff(c0, c1),
            'trace': trace_diff(*traces) if len(traces) == 2 else None}


def profile_graph(out: Path, profile_dir: Path, seconds: int) -> dict:
    """A run long enough for `seconds` of py-spy on every node (from the plant's first
    progress line), stopped once done; its cycle time under the profiler."""
    proc, log, run_dir = start_graph(max(60.0, 3.0 * seconds), out)
    pids: dict[str, int] = {}
    try:
        while proc.poll() is None:
            if len(pids) < len(NODES):
                pids = node_pids(proc.pid)
            st = read_json(run_dir / 'plant_status.json')
            if st and st['state'] == 'running' and len(pids) == len(NODES):
                w0 = time.monotonic()
                profile_all(pids, profile_dir, seconds)
                w1 = time.monotonic()
                st1 = read_json(run_dir / 'plant_status.json') or st
                # the status is written every 6 s of plant time: a coarse count
                return {'profiled': all((profile_dir / f'{n}.raw').exists() for n in NODES),
                        'cycle_ms_upper': 1e3 * (w1 - w0) / n if (n := st1['lockstep_rounds']
                                                                 - st['lockstep_rounds'])
                        else float('nan')}
            time.sleep(0.05)
    finally:
        stop_graph(proc, log)
    return {'profiled': False}


# -- the floor ----------------------------------------------------------------------------
# Floors: 'raw' and 'typed' are the bare ring (five hops); 'same' carries every message the
# graph carries at a tick, with no work done on it: /clock to the sim-time nodes that read it
# (rclpy's TimeSource, use_sim_time: the controller alone; the protocol itself reads none),
# ready(k), the true fault, and a recorder stand-in that takes what the recorder takes (raw)
# and writes nothing; typed where the nodes are, raw where they are. 'previous' is the tick
# as the graph carried it before its cuts: /clock to four readers, the estimate on three
# topics (fault_estimate, fault, residual), the command on Float64MultiArray too (read by
# nobody), the recorder taking fault and residual. Options of 'same' for what-if runs
# (--floor-variants): without /clock, without the true fault, without the recorder.
CLOCK_READERS = ('relay', 'observer', 'controller', 'recorder')
FLOORS = {
    'raw': {'typed': False, 'same': False, 'clock': [], 'truth': False, 'estimates': 1,
            'commands': False, 'recorder': False},
    'typed': {'typed': True, 'same': False, 'clock': [], 'truth': False, 'estimates': 1,
              'commands': False, 'recorder': False},
    'same': {'typed': True, 'same': True, 'clock': ['controller'], 'truth': True,
             'estimates': 1, 'commands': False, 'recorder': True},
    'previous': {'typed': True, 'same': True, 'clock': list(CLOCK_READERS), 'truth': True,
                 'estimates': 3, 'commands': True, 'recorder': True},
}
VARIANTS = {
    'same, no /clock': {**FLOORS['same'], 'clock': []},
    'same, no true fault': {**FLOORS['same'], 'truth': False},
    'same, no recorder': {**FLOORS['same'], 'recorder': False},
    'same, no /clock, true fault, recorder': {**FLOORS['same'], 'clock': [], 'truth': False,
                                              'recorder': False},
}
F = '/bench_lockstep'
F_TRUTH, F_FAULT, F_RESIDUAL = f'{F}/true_fault', f'{F}/fault', f'{F}/residual'
F_COMMANDS = f'{F}/commands'


def recorded(spec: dict) -> list[str]:
    """The floor's topics the recorder stand-in takes."""
    return [F_STATE, F_DELAYED, F_COMMAND] + ([F_TRUTH] if spec['truth'] else []) + (
        [F_FAULT, F_RESIDUAL] if spec['estimates'] == 3 else [F_ESTIMATE])


FLOOR_LABELS = {'raw': 'bare ring, bytes in and out',
                'typed': 'bare ring, JointState objects in and out',
                'same': "every message of the graph's tick, no work",
                'previous': "every message of the graph's tick before its cuts, no work"}


def floor_topology(spec: dict) -> dict[str, tuple[int, int]]:
    """{topic: (publishers, subscribers)} of a floor, for the plant stand-in's start."""
    rec = int(spec['recorder'])
    taken = recorded(spec) if rec else []
    topo = {F_STATE: (1, 1 + rec), F_DELAYED: (1, 2 + rec),
            F_ESTIMATE: (1, 1 + (F_ESTIMATE in taken)), F_COMMAND: (1, 1 + rec)}
    if spec['same']:
        topo['/lockstep/ready'] = (1, 1)  # ftc_common.lockstep.READY_TOPIC
    readers = [r for r in spec['clock'] if rec or r != 'recorder']
    if readers:  # TimeSource in each
        topo['/clock'] = (1, len(readers))
    if spec['truth']:
        topo[F_TRUTH] = (1, rec)
    if spec['estimates'] == 3:
        topo.update({F_FAULT: (1, rec), F_RESIDUAL: (1, rec)})
    if spec['commands']:
        topo[F_COMMANDS] = (1, 0)
    return topo


def run_floor(cycles: int, spec: dict, profile_dir: Path | None = None, each: int = 0,
              tracer: Tracer | None = None) -> dict:
    """The floor ring for `cycles` (after 400 of warm-up), with the tracer's sums if one is
    given; with profile_dir, py-spy --native on its processes for `each` s instead (the ring
    runs until that is done)."""
    me = os.path.abspath(__file__)
    arg = ['--spec', json.dumps(spec)]
    names = [*RING, 'recorder'] if spec['recorder'] else list(RING)
    cmds = {n: [sys.executable, me, '--role', n, *arg] for n in names}
    if spec == FLOORS['raw']:  # the pass-through of bench/relay.py
        for n, a, b in (('relay', F_STATE, F_DELAYED), ('observer', F_DELAYED, F_ESTIMATE)):
            cmds[n] = [sys.executable, os.path.join(HERE, '_passthrough.py'), a, b,
                       '--ros-args', '-r', f'__node:=floor_{n}']
    cmds['plant'] += ['--cycles', str(cycles if profile_dir is None else 10 ** 9)]
    procs = {n: subprocess.Popen(c, stdout=subprocess.PIPE if n == 'plant' else
                                 subprocess.DEVNULL, stderr=subprocess.DEVNULL, text=True,
                                 env=tracer.env() if tracer else None)
             for n, c in sorted(cmds.items(), key=lambda nc: nc[0] == 'plant')}
    pids = {n: procs[n].pid for n in names}
    c0 = w0 = t0 = None
    result: dict = {'error': 'the floor plant ended without a result'}
    try:
        for line in procs['plant'].stdout:
            if line.startswith('START'):
                c0, w0 = cpu_of(pids), time.monotonic()
                t0 = tracer.read(pids) if tracer else None
                if profile_dir is not None:
                    profile_all(pids, profile_dir, each)
                    return {}
            elif line.startswith('END'):  # (the plant stand-in waits for SIGINT)
                c1, w1 = cpu_of(pids), time.monotonic()
                result = json.loads(line[3:])
                result.update(cpu=cpu_diff(c0, c1), wall_s=w1 - w0,
                              trace=trace_diff(t0, tracer.read(pids)) if tracer else None)
                break
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs.values():
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
    return result


def _spin(node, done) -> None:
    """The nodes' spin loop (ftc_common.spin.run_node): spin_once on FTC_EXECUTOR."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from ftc_common.spin import make_executor, release
    executor = make_executor()
    executor.add_node(node)
    try:
        while rclpy.ok() and not done():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        release(executor, node)


def floor_role(a) -> None:
    """One process of a floor (bench/lockstep.py --role plant|relay|observer|controller|
    recorder --spec JSON): passes messages on, computes nothing."""
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock as ClockMsg
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from ftc_common import lockstep
    from ftc_common.qos import LOSSLESS_QOS, OUTPUT_QOS, STATE_QOS
    from ftc_common.stamps import ns_to_stamp

    spec = json.loads(a.spec)
    same = spec['same']
    clock = a.role in spec['clock'] or (a.role == 'plant' and bool(spec['clock']))
    raw_in = not spec['typed']  # the bare ring; 'same' sets typed: the nodes' own choices
    rclpy.init()
    names = ['joint1', 'joint2']
    kw = ({'parameter_overrides': [Parameter('use_sim_time', value=True)]}
          if clock and a.role != 'plant' else {})
    node = Node(f'floor_{a.role}', **kw)

    if a.role == 'relay':  # raw in and out in 'same', as the relay is
        raw = raw_in or same
        pub = node.create_publisher(JointState, F_DELAYED, QoSProfile(
            depth=5000, reliability=ReliabilityPolicy.RELIABLE))
        ready = lockstep.ReadyPublisher(node) if same else None
        k = [0]

        def on_state(m):
            pub.publish(m)
            if ready is not None:
                k[0] += 1
                ready.publish(k[0] * 5_000_000, k[0] * 5_000_000)
        node.create_subscription(JointState, F_STATE, on_state, QoSProfile(
            depth=5000, reliability=ReliabilityPolicy.RELIABLE), raw=raw)

    elif a.role == 'observer':  # the estimate (and, in 'previous', the fault and residual)
        outs = [(node.create_publisher(JointState, t, OUTPUT_QOS), JointState(name=names))
                for t in [F_ESTIMATE, F_FAULT, F_RESIDUAL][:spec['estimates']]]

        def on_sample(m):
            for pub, out in outs:
                out.header.stamp = m.header.stamp
                out.effort = [0.0, 0.0]
                pub.publish(out)
        node.create_subscription(JointState, F_DELAYED, on_sample, LOSSLESS_QOS)

    elif a.role == 'controller':  # answers once it has every input of the tick
        pub = node.create_publisher(JointState, F_COMMAND, OUTPUT_QOS)
        pub_u = node.create_publisher(Float64MultiArray, F_COMMANDS, OUTPUT_QOS) \
            if spec['commands'] else None
        cmd = JointState(name=names)
        inputs = ['sample', 'estimate'] + (['ready'] if same else [])
        count = dict.fromkeys(inputs, 0)
        state = {'sent': 0, 'last': None}

        def answer():
            if all(count[i] > state['sent'] for i in inputs):
                state['sent'] += 1
                if raw_in:
                    pub.publish(state['last'])  # the sample's bytes, as a JointState
                    return
                if pub_u is not None:
                    pub_u.publish(Float64MultiArray(data=[0.0, 0.0]))
                cmd.header.stamp = state['last'].header.stamp
                cmd.effort = [0.0, 0.0]
                pub.publish(cmd)

        def counter(i):
            def on(m, *_):
                count[i] += 1
                if i == 'sample':
                    state['last'] = m
                answer()
            return on
        node.create_subscription(JointState, F_DELAYED, counter('sample'), STATE_QOS,
                                 raw=raw_in)
        node.create_subscription(JointState, F_ESTIMATE, counter('estimate'), STATE_QOS,
                                 raw=raw_in)
        if same:
            lockstep.subscribe_ready(node, counter('ready'))

    elif a.role == 'recorder':  # takes what the recorder takes, raw, and drops it
        keep_all = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        keep_all.history = LOSSLESS_QOS.history
        for t in recorded(spec):
            node.create_subscription(JointState, t, lambda data: None, keep_all, raw=True)

    else:  # plant: publishes sample k, waits for the command, publishes k + 1
        pub = node.create_publisher(JointState, F_STATE, OUTPUT_QOS)
        pub_clock = node.create_publisher(ClockMsg, '/clock', 10) if clock else None
        pub_truth = node.create_publisher(JointState, F_TRUTH, OUTPUT_QOS) \
            if spec['truth'] else None
        msg, truth = JointState(name=names), JointState(name=names)
        data = serialize_message(JointState(name=names, position=[0.0, 0.0],
                                            velocity=[0.0, 0.0], effort=[0.0, 0.0]))
        topology = floor_topology(spec)
        warmup, total = 400, 400 + a.cycles
        s = {'k': 0, 'since': None, 'prev': None, 'stalls': 0, 't0': None, 'periods': []}

        def publish():
            if raw_in:
                pub.publish(data)
                return
            stamp = ns_to_stamp(s['k'] * 5_000_000)
            if pub_clock is not None:
                pub_clock.publish(ClockMsg(clock=stamp))
            msg.header.stamp = stamp
            msg.position = [float(s['k']), 0.0]
            msg.velocity = [0.0, 0.0]
            msg.effort = [0.0, 0.0]
            pub.publish(msg)
            if pub_truth is not None:
                truth.header.stamp = stamp
                truth.effort = [0.0, 0.0]
                pub_truth.publish(truth)

        def connected() -> bool:
            return all(node.count_publishers(t) >= p and node.count_subscribers(t) >= n
                       for t, (p, n) in topology.items())

        def watch():
            now = time.monotonic()
            if s['prev'] is None:  # not started
                if not connected():
                    s['since'] = None
                elif s['since'] is None:
                    s['since'] = now
                elif now - s['since'] >= FLOOR_SETTLE:
                    s['prev'] = now
                    publish()
            elif now - s['prev'] > 1.0:  # a lost message: say so, go on
                s['stalls'] += 1
                s['prev'] = now
                publish()

        def on_command(_m):
            now = time.monotonic()
            s['k'] += 1
            if s['k'] == warmup:
                s['t0'], s['stalls'] = now, 0  # stalls in the window only
                print('START', flush=True)
            elif s['k'] > warmup:
                s['periods'].append(now - s['prev'])
            s['prev'] = now
            if s['k'] >= total:
                print('END ' + json.dumps({'cycles': a.cycles, 'own_wall_s': now - s['t0'],
                                           'stalls': s['stalls'],
                                           'period_ms': stats_ms(s['periods'])}), flush=True)
                return  # and stays until SIGINT: the parent reads its CPU first
            publish()
        node.create_subscription(JointState, F_COMMAND, on_command, STATE_QOS, raw=raw_in)
        node.create_timer(0.05, watch, clock=Clock(clock_type=ClockType.STEADY_TIME))
    _spin(node, lambda: False)


# -- profile analysis ---------------------------------------------------------------------
FRAME = re.compile(r'^(?P<func>.*) \((?P<path>[^()]*?)(?::(?P<line>\d+))?\)$')
MSG_FILE = re.compile(r'(^|/)(?P<pkg>\w+)/msg/_\w+\.py$')
SPIN_FRAMES = {('run_node', 'ftc_common/spin.py'), ('main', 'ftc_bringup/recorder_node.py'),
               ('main', '_passthrough.py'), ('_spin', 'lockstep.py')}
TIMER_FUNCS = {'DiagnosticsPublisher.publish', 'Participant._check', 'ControllerNode._check_stall',
               'PlantNode._publish_origin', 'PlantNode._lockstep_startup',
               'RecorderNode._discover'}
OUTPUT_FUNCS = {'PlantNode._publish', 'PlantNode._publish_due', 'ReadyPublisher.publish',
                'ControllerNode._command', 'ObserverNode._on_sample', 'RelayNode._lockstep_step'}
COMPUTE_PREFIXES = ('manip_model/', 'manip_plant/', 'netdelay_relay/', 'fault_observer/',
                    'ftc_controller/', 'ftc_bringup/bag.py', 'rosbags/', 'ftc_analysis/')
# native frames (py-spy --native): what rcl / rmw / Fast DDS / the type support are doing
NATIVE_PUBLISH = re.compile(r'rcl_publish|rmw_publish|convert_from_py|DataWriterImpl::write')
NATIVE_TAKE = re.compile(r'rcl_take|rmw_take|rmw_fastrtps_\w*::_take|convert_to_py|'
                         r'DataReaderImpl::(read|take)|deserialize')
NATIVE_WAIT = re.compile(r'^(pthread_cond_(timed)?wait|__futex|futex_|epoll_wait|poll|ppoll|'
                         r'select|nanosleep|clock_nanosleep|sem_(timed)?wait|syscall|'
                         r'__GI___(poll|futex)|do_futex_wait)')


def parse_frame(s: str) -> tuple[str, str, int]:
    m = FRAME.match(s)
    if not m:
        return s, '', 0
    return m['func'], m['path'], int(m['line'] or 0)


def read_raw(path: Path) -> list[tuple[list[tuple[str, str, int]], int]]:
    stacks = []
    if not path.exists():
        return stacks
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        st, n = line.rsplit(' ', 1)
        stacks.append(([parse_frame(f) for f in st.split(';')], int(n)))
    return stacks


_MSG_KINDS: dict[str, list] = {}


def msg_kind(path: str, line: int) -> str:
    """'init', 'setter', 'getter' or 'other': what a line of a generated message module is."""
    if path not in _MSG_KINDS:
        spans = []
        m = MSG_FILE.search(path)
        try:
            mod = f"{m['pkg']}.msg.{Path(path).stem}"
            src = Path(importlib.util.find_spec(mod).origin).read_text()
            for fn in ast.walk(ast.parse(src)):
                if isinstance(fn, ast.FunctionDef):
                    decos = [ast.unparse(d) for d in fn.decorator_list]
                    kind = ('init' if fn.name == '__init__' else
                            'setter' if any(d.endswith('.setter') for d in decos) else
                            'getter' if any(d.endswith('property') for d in decos) else 'other')
                    spans.append((fn.lineno, fn.end_lineno, kind))
        except Exception:  # noqa: BLE001 - unknown module: 'other'
            pass
        _MSG_KINDS[path] = spans
    for a, b, kind in _MSG_KINDS[path]:
        if a <= line <= b:
            return kind
    return 'other'


def is_spin(func: str, path: str) -> bool:
    return any(func == f and path.endswith(p) for f, p in SPIN_FRAMES)


def is_python(path: str, line: int) -> bool:
    return line > 0 or path.endswith('.py')


def is_node_code(path: str) -> bool:
    return (path.endswith('_node.py') or path.startswith('ftc_common/')
            or path.endswith(('lockstep.py', '_passthrough.py')))


def base_func(func: str) -> str:
    return func.split('.<locals>')[0]


def is_idle(frames) -> bool:
    """A sample blocked in a wait: a wait among the innermost native frames (py-spy --native
    does not always leave idle samples out)."""
    for func, path, line in reversed(frames[-4:]):
        if is_python(path, line):
            return False
        if NATIVE_WAIT.match(func):
            return True
    return False


def classify(frames: list[tuple[str, str, int]]) -> str:
    """The stage of one sample (see the module docstring): the innermost frame that tells."""
    if is_idle(frames):
        return 'idle'
    for func, path, _ in frames:
        if func in TIMER_FUNCS:  # (a lambda defined in one is not the timer)
            return 'timers'
        if path.startswith('rclpy/time_source.py'):
            return '/clock'
    msg_seen = None
    for func, path, line in reversed(frames):
        bf = base_func(func)
        if not is_python(path, line):  # a native frame
            if NATIVE_PUBLISH.search(func):
                return 'publish'
            if NATIVE_TAKE.search(func):
                return 'take'
            continue
        if bf == 'Publisher.publish':
            return 'publish'
        if MSG_FILE.search(path):
            kind = msg_kind(path, line)
            if kind == 'getter':
                return 'take'
            msg_seen = msg_seen or kind
            continue
        if is_spin(func, path):
            return 'take' if msg_seen else 'executor'
        if path.startswith('rclpy/'):
            continue
        if bf == 'parse_joint_state':
            return 'take'
        if path.endswith('sitecustomize.py'):  # the tracer's wrappers
            continue
        if msg_seen:  # a message built by our code: the output
            return 'build' if is_node_code(path) else 'compute'
        if path.startswith(COMPUTE_PREFIXES) and not path.endswith('_node.py'):
            return 'compute'
        if is_node_code(path):
            return 'build' if bf in OUTPUT_FUNCS else 'glue'
    return 'executor' if any(is_spin(f, p) for f, p, _ in frames) else 'glue'


def callback_split(stacks) -> tuple[dict[str, float], int]:
    """Shares of the samples inside a traced data callback (not in a publication, a timer
    or the TimeSource) by what the callback's own code does: take(py), compute, build, glue."""
    counts = collections.Counter()
    for frames, n in stacks:
        if not any(f.endswith('traced') and p.endswith('sitecustomize.py') for f, p, _ in frames):
            continue
        c = classify(frames)
        if c in ('publish', 'timers', '/clock', 'idle'):
            continue
        counts[{'take': 'take(py)', 'compute': 'compute', 'build': 'build'}.get(c, 'glue')] += n
    total = sum(counts.values())
    return {k: counts[k] / total if total else 0.0 for k in ('take(py)', 'compute', 'build',
                                                             'glue')}, total


def stage_shares(stacks) -> tuple[dict[str, float], int, float]:
    """Shares of the on-CPU samples by stage, their number, and the share of idle samples."""
    counts = collections.Counter()
    for frames, n in stacks:
        counts[classify(frames)] += n
    idle = counts.pop('idle', 0)
    total = sum(counts.values())
    return ({s: counts[s] / total if total else float('nan') for s in STAGES}, total,
            idle / (total + idle) if total + idle else float('nan'))


def top_functions(stacks, n: int = 8) -> dict[str, list]:
    """[(share, 'func (file)')] of the on-CPU samples: 'self' (the innermost frame, native
    ones included), 'self_python' (the innermost Python frame: what the Python code was doing,
    C it called included) and 'inclusive'."""
    own, own_py, incl = collections.Counter(), collections.Counter(), collections.Counter()
    total = 0
    for frames, c in stacks:
        if is_idle(frames):
            continue
        total += c
        names = [f'{f} ({p})' for f, p, _ in frames]
        own[names[-1]] += c
        py = [nm for nm, (_, p, ln) in zip(names, frames) if is_python(p, ln)]
        own_py[py[-1] if py else names[-1]] += c
        for name in set(names):
            incl[name] += c
    total = total or 1
    skip = ('<module>', 'main (', 'run_node (', 'CallbackGuard.', '_wrap.<locals>.traced',
            'publish (sitecustomize')
    return {'self': [(v / total, k) for k, v in own.most_common(n)],
            'self_python': [(v / total, k) for k, v in own_py.most_common(n)],
            'inclusive': [(v / total, k) for k, v in incl.most_common(3 * n + 10)
                          if not k.startswith(skip) and not k.startswith('0x')][:n]}


def flame_svg(stacks, path: Path, title: str) -> None:
    """A plain flame graph (SVG, root at the bottom) of collapsed stacks."""
    from xml.sax.saxutils import escape
    root: dict = {}
    for frames, c in stacks:
        node = root
        for f, p, _ in frames:
            child = node.setdefault(f'{f} ({p})', [0, {}])
            child[0] += c
            node = child[1]
    total = sum(v[0] for v in root.values()) or 1
    width, row = 1600.0, 16

    def depth(d):
        return 1 + max((depth(v[1]) for v in d.values()), default=0)
    height = (depth(root) + 2) * row
    rects = []

    def draw(d, x, level):
        for name, (count, kids) in sorted(d.items()):
            w = width * count / total
            if w >= 0.3:
                y = height - (level + 2) * row
                hue = 20 + (hash(name) % 40)
                label = escape(name if w > 7 * len(name) else name[:int(w / 7)])
                rects.append(f'<g><title>{escape(name)}: {count} ({100 * count / total:.1f} %)'
                             f'</title><rect x="{x:.1f}" y="{y}" width="{w:.1f}" '
                             f'height="{row - 1}" fill="hsl({hue},90%,60%)"/>'
                             + (f'<text x="{x + 2:.1f}" y="{y + 12}" font-size="11">{label}'
                                f'</text>' if w > 20 else '') + '</g>')
                draw(kids, x, level + 1)
            x += w
    draw(root, 0.0, 0)
    path.write_text(f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0f}" '
                    f'height="{height}" font-family="monospace"><text x="4" y="14">'
                    f'{escape(title)} ({total} samples)</text>' + ''.join(rects) + '</svg>')


def analyse(profile_dir: Path, nodes, label: str) -> dict:
    """Per node: stage shares of the samples, the callback split, top functions; writes
    flame graphs and the top-function lists beside the raw profiles."""
    out, lines = {}, [f'# {label}: top functions, share of the on-CPU samples of the main '
                      'thread\n']
    for name in nodes:
        stacks = read_raw(profile_dir / f'{name}.raw')
        shares, total, idle = stage_shares(stacks)
        split, in_callbacks = callback_split(stacks)
        top = top_functions(stacks, 12)
        out[name] = {'shares': shares, 'samples': total, 'idle_samples': idle,
                     'callback_split': split, 'callback_samples': in_callbacks, **top}
        if stacks:
            flame_svg(stacks, profile_dir / f'{name}.svg', f'{label}: {name}')
        inside = ('; inside the callbacks ' + ', '.join(
            f'{k} {100 * v:.1f} %' for k, v in split.items())) if in_callbacks else ''
        lines.append(f'\n## {name} ({total} on-CPU samples; stages ' + ', '.join(
            f'{s} {100 * shares[s]:.1f} %' for s in STAGES) + inside + ')\n' + ''.join(
            f'{kind}:\n' + ''.join(f'  {100 * v:5.1f} %  {k}\n' for v, k in top[kind])
            for kind in ('self', 'self_python', 'inclusive')))
    (profile_dir / 'top_functions.md').write_text(''.join(lines))
    return out


# -- report -------------------------------------------------------------------------------
def per_cycle_ms(cpu: dict, cycles: int) -> dict:
    return {k: 1e3 * v / cycles for k, v in cpu.items()}


def cpu_ms(ms: dict) -> float:
    return ms['main'] + ms['dds'] + ms['other']


def node_stages(run: dict, prof: dict | None) -> dict[str, dict[str, float]]:
    """ms per cycle by TSTAGES of each node's main thread, from a traced run (and py-spy's
    split of the callbacks' own time; without it that time is all 'glue')."""
    out = {}
    for name, tr in (run.get('trace') or {}).items():
        main = per_cycle_ms(run['cpu'][name], run['cycles'])['main']
        st = trace_stages(tr, run['cycles'], main)
        split = (prof or {}).get(name, {}).get('callback_split') or {'glue': 1.0}
        cb = st.pop('callbacks', 0.0)
        for k, v in split.items():
            st[k] = st.get(k, 0.0) + v * cb
        out[name] = {s: st.get(s, 0.0) for s in TSTAGES}
    return out


def print_graph(g: dict, stages: dict | None) -> None:
    cyc, wall = g['cycles'], g['wall_s']
    cycle_ms = 1e3 * wall / cyc
    print(f"graph: {cyc} cycles (plant time {g['t0']:g}-{g['t1']:g} s) in {wall:.2f} s wall: "
          f"{cycle_ms:.3f} ms a cycle (real-time factor {cyc / 200.0 / wall:.2f}; run "
          f"{g['status']})")
    print(f"  {'node':10s} {'CPU ms/cycle':>12s} = {'main':>6s} + {'dds':>5s} + {'other':>5s} "
          f"{'runq':>6s} {'idle':>6s}" + (' | main thread by stage [%]: ' + ' '.join(
              f'{s:>9s}' for s in TSTAGES) if stages else ''))
    total = collections.Counter()
    for name in NODES:
        ms = per_cycle_ms(g['cpu'][name], cyc)
        total.update(ms)
        row = (f"  {name:10s} {cpu_ms(ms):12.3f} = {ms['main']:6.3f} + {ms['dds']:5.3f} + "
               f"{ms['other']:5.3f} {ms['runq']:6.3f} {cycle_ms - cpu_ms(ms):6.3f}")
        if stages and name in stages:
            st = stages[name]
            main = sum(st.values()) or 1.0
            row += ' | ' + ' ' * 26 + ' '.join(f'{100 * st[s] / main:9.1f}' for s in TSTAGES)
        print(row)
    row = (f"  {'all five':10s} {cpu_ms(total):12.3f} = {total['main']:6.3f} + "
           f"{total['dds']:5.3f} + {total['other']:5.3f} {total['runq']:6.3f} {'':6s}")
    if stages:
        st = {s: sum(v[s] for v in stages.values()) for s in TSTAGES}
        row += ' | ms/cycle, traced run:      ' + ' '.join(f'{st[s]:9.3f}' for s in TSTAGES)
    print(row)
    ring = sum(cpu_ms(per_cycle_ms(g['cpu'][n], cyc)) for n in RING)
    print(f'  (CPU of all threads over the window; runq: runnable, waiting for a core; idle: '
          f'cycle - CPU.) Ring without the recorder {ring:.3f} ms/cycle; two cores hold '
          f'{2 * cycle_ms:.3f} ms a cycle')


def cycle_cpu_ms(cpu: dict, cycles: int) -> float:
    """CPU [ms] a cycle of all the processes, every thread."""
    return sum(cpu_ms(per_cycle_ms(v, cycles)) for v in cpu.values())


def print_floor(label: str, f: dict, graph_ms: float | None) -> float | None:
    if 'error' in f:
        print(f"floor, {label}: {f['error']}")
        return None
    ms = {n: per_cycle_ms(v, f['cycles']) for n, v in f['cpu'].items()}
    cycle_ms = 1e3 * f['own_wall_s'] / f['cycles']
    p = f['period_ms']
    print(f"floor, {label}: {f['cycles']} cycles in {f['own_wall_s']:.2f} s: {cycle_ms:.3f} ms "
          f"a cycle (median {p['median']:.3f}, p99 {p['p99']:.3f}, max {p['max']:.2f}; "
          f"{f['stalls']} stalls in it)" + (f'; graph / floor {graph_ms / cycle_ms:.2f}'
                                      if graph_ms else ''))
    print('  CPU ms/cycle ' + ', '.join(f"{n} {cpu_ms(v):.3f} (main {v['main']:.3f})"
                                         for n, v in ms.items())
          + f' = {sum(cpu_ms(v) for v in ms.values()):.3f}; runq '
          f"{sum(v['runq'] for v in ms.values()):.3f}")
    return cycle_ms


def short_key(key: str) -> str:
    for a, b in (('callback ', 'cb '), ('CallbackGuard.__call__.<locals>.guarded', 'guarded'),
                 ('floor_role.<locals>.', ''), ('counter.<locals>.', ''),
                 ('RecorderNode._discover.<locals>.<lambda>', 'lambda'),
                 ('subscribe_ready.<locals>.<lambda>', 'lambda'),
                 ('TimeSource.clock_callback', 'TimeSource'), ('/bench_lockstep', '~')):
        key = key.replace(a, b)
    return key


def print_calls(label: str, run: dict, nodes, n: int = 8) -> None:
    """The tracer's items per node: calls a cycle x us a call (largest ms a cycle first)."""
    cyc = run['cycles']
    print(f'{label}: main-thread CPU by item, calls/cycle x us/call (pre = spin_once before '
          'the callback; ~ = the floor\'s topics):')
    for name in nodes:
        tr = (run.get('trace') or {}).get(name)
        if not tr:
            continue
        items = sorted(tr.items(), key=lambda kv: -kv[1][1])[:n]
        print(f'  {name}: ' + '; '.join(f'{short_key(k)} {calls / cyc:.2f} x '
                                        f'{1e-3 * ns / calls:.0f}' for k, (calls, ns) in items))


def print_top(prof: dict, nodes, n: int = 4, native: bool = False) -> None:
    for name in nodes:
        p = prof.get(name)
        if not p or not p['samples']:
            continue
        pad = ' ' * (len(name) + 2)
        if native:
            print(f"  {name}: self " + '; '.join(f'{100 * s:.0f} % {k}'
                                                 for s, k in p['self'][:n]))
        print(f"  {pad if native else name + ': '}self{' (Python)' if native else ''} "
              + '; '.join(f'{100 * s:.0f} % {k}' for s, k in p['self_python'][:n]))
        print(f"  {pad}inclusive " + '; '.join(f'{100 * s:.0f} % {k}'
                                               for s, k in p['inclusive'][:n]))


def main() -> int:
    ap = argparse.ArgumentParser(description=' '.join(__doc__.split('\n\n')[0].split()))
    ap.add_argument('--seconds', type=float, default=20.0,
                    help='plant time of the graph runs [s] (the window leaves out its first '
                    'and last tenth)')
    ap.add_argument('--profile', action='store_true',
                    help='the stage table: a traced graph run with py-spy (nonblocking) on '
                    'every node, and traced floors')
    ap.add_argument('--native', action='store_true',
                    help='also a graph run with py-spy --native (C++ frames; slow, pauses the '
                    'nodes) and the same for the floors')
    ap.add_argument('--native-seconds', type=int, default=20,
                    help='py-spy --native time of the graph [s] (half that for each floor)')
    ap.add_argument('--floor-variants', action='store_true',
                    help="also the 'same messages' floor without /clock, without the true "
                    'fault, without the recorder, and without all three')
    ap.add_argument('--role', choices=NODES, help=argparse.SUPPRESS)
    ap.add_argument('--spec', help=argparse.SUPPRESS)
    ap.add_argument('--cycles', type=int, default=0, help=argparse.SUPPRESS)
    a, _ = ap.parse_known_args()
    if a.role:
        floor_role(a)
        return 0
    if (a.profile or a.native) and not py_spy():
        print('--profile and --native need py-spy: .venv/bin/pip install py-spy',
              file=sys.stderr)
        return 2
    work = Path(tempfile.mkdtemp(prefix='bench_lockstep_'))
    print(f"bench/lockstep.py: {SCENARIO[:-5]} for {a.seconds:g} s of plant time at 200 Hz, "
          f"lockstep; executor {os.environ.get('FTC_EXECUTOR', 'events')}, transports "
          f"{os.environ.get('FASTDDS_BUILTIN_TRANSPORTS', 'default')}, {os.cpu_count()} cores, "
          f'load {os.getloadavg()[0]:.2f} at the start', flush=True)
    g = run_graph(a.seconds, work / 'graph')
    if 'error' in g:
        print(f"graph: {g['error']}")
        return 1
    cycles = g['cycles']
    specs = {**FLOORS, **(VARIANTS if a.floor_variants else {})}
    floors = {kind: run_floor(cycles, spec) for kind, spec in specs.items()}
    traced = prof = stages = None
    tfloors: dict = {}
    if a.profile:
        tracer = Tracer(work)
        traced = run_graph(a.seconds, work / 'graph_traced', tracer, work / 'profile_graph')
        if 'error' in traced or not traced['trace']:
            print(f"traced graph: {traced.get('error', 'no trace')}")
            traced = None
        else:
            prof = analyse(work / 'profile_graph', NODES, 'graph (nonblocking)')
            stages = node_stages(traced, prof)
        tfloors = {kind: run_floor(cycles, FLOORS[kind], tracer=tracer) for kind in FLOORS}
    nprof, nfprof = None, {}
    if a.native:
        gp = profile_graph(work / 'graph_native', work / 'native_graph', a.native_seconds)
        nprof = analyse(work / 'native_graph', NODES, 'graph (native)') \
            if gp['profiled'] else None
        for kind, spec in FLOORS.items():
            d = work / f'native_floor_{kind}'
            run_floor(cycles, spec, d, max(1, a.native_seconds // 2))
            nfprof[kind] = analyse(d, NODES if spec['recorder'] else RING, f'floor {kind}')
    print_graph(g, stages)
    graph_ms = 1e3 * g['wall_s'] / cycles
    for kind, f in floors.items():
        print_floor(f'{kind} ({FLOOR_LABELS.get(kind, "what-if")})', f, graph_ms)
    cpu = {'graph': cycle_cpu_ms(g['cpu'], cycles),
           **{k: cycle_cpu_ms(f['cpu'], f['cycles']) for k, f in floors.items()
              if 'error' not in f}}
    if {'same', 'previous'} <= set(cpu):
        print(f"figure: CPU a cycle: graph {cpu['graph']:.2f} ms, its floor {cpu['same']:.2f} ms "
              f"({cpu['graph'] / cpu['same']:.2f}x); the floor of the tick before its cuts "
              f"{cpu['previous']:.2f} ms ({cpu['previous'] / cpu['same']:.2f}x this one's)")
    if traced:
        print(f"traced run (the stage table; tracer and py-spy on): {traced['cycles']} cycles, "
              f"{1e3 * traced['wall_s'] / traced['cycles']:.3f} ms a cycle; main-thread CPU "
              'ms/cycle ' + ', '.join(f'{n} {v:.3f}' for n, v in (
                  (n, per_cycle_ms(traced['cpu'][n], traced['cycles'])['main'])
                  for n in NODES)))
        print('  stages: spin+take = spin_once before each data callback (wake-up, rcl take, '
              'deserialize, dispatch); take(py), compute, build (the outgoing messages), glue: '
              'the callbacks\' own code, split by py-spy; publish = Publisher.publish; /clock = '
              "rclpy's TimeSource; timers; rest = the main thread's CPU outside all of these")
        print_calls('traced graph', traced, NODES)
        for kind, f in tfloors.items():
            if 'error' not in f and f.get('trace'):
                print_calls(f'traced floor {kind} '
                            f"({1e3 * f['own_wall_s'] / f['cycles']:.3f} ms a cycle)", f,
                            list(f['trace']), 5)
    if prof:
        print('top functions (traced run, py-spy --nonblocking -r 200), share of the main '
              "thread's samples:")
        print_top(prof, NODES)
    if nprof:
        print(f'native profiles (py-spy --native -r {PROFILE_RATE}, {a.native_seconds} s, all '
              f"nodes at once, a run of its own: {gp.get('cycle_ms_upper', float('nan')):.1f} "
              'ms a cycle at most under it), stage shares of the on-CPU samples [%]:')
        for name in NODES:
            print(f'  {name:10s} ' + ' '.join(f'{s} {100 * nprof[name]["shares"][s]:.0f}'
                                               for s in STAGES))
        for kind, p in nfprof.items():
            print(f'  floor {kind}: ' + '; '.join(
                f'{n} ' + ' '.join(f'{s} {100 * v["shares"][s]:.0f}' for s in STAGES
                                   if v['shares'][s] >= 0.005) for n, v in p.items()))
        print_top(nprof, NODES, native=True)
    (work / 'result.json').write_text(json.dumps(
        {'graph': g, 'floors': floors, 'traced': traced, 'traced_floors': tfloors,
         'stages': stages, 'profile': prof, 'native': nprof, 'native_floors': nfprof},
        indent=1, default=str))
    extra = ', traces, raw profiles, flame graphs (*.svg), top functions (top_functions.md)' \
        if a.profile or a.native else ''
    print(f'  (logs, bags{extra} and result.json under {work}; load '
          f'{os.getloadavg()[0]:.2f} at the end)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
