"""ftc-replay BAG --diagnose: a recorded run's delayed samples diagnosed again by a fresh
fault_observer, with its own parameters or others, and compared.

    ftc-replay RUN/bag --diagnose [--set NAME=VALUE ...] [--params FILE] [--rate R] [--out DIR]

The observer starts with the run's own parameters (RUN/params/fault_observer.yaml, or
--params) and every --set (a fault_observer parameter, docs/parameters.md), checked before
anything starts. Its stamp bound is switched off (max_stamp_offset, max_future_stamp 0): a
recorded sample is as old as the recording, and the observer integrates on the samples' own
stamps, never on its clock. The bag's /joint_states_delayed is replayed at x`rate` with
acknowledgement pacing (ftc-replay --wait-for-all-acked), so that none is lost however slow the
observer is; its estimates go to a new bag, DIR/bag (default RUN/diagnosis/bag).

The report (printed, and DIR/diagnosis.json) says: how many samples were answered; whether the
node's estimates equal those of the same observer run here on the same samples (the
ObserverRuntime the node runs: a lockstep re-run), to the bit; and the estimate against the
recorded one and against the plant's true fault, when the bag holds them. Exit status 0 when
every sample was diagnosed, 1 otherwise (with the observer's reason), 2 for bad arguments.
"""
from __future__ import annotations

import json
import threading
import time
from argparse import Namespace
from collections import Counter
from functools import partial
from pathlib import Path

import numpy as np
import yaml

from ftc_analysis.bagdata import ESTIMATE, OLD_ESTIMATE, TRUE_FAULT

SAMPLES = '/joint_states_delayed'
# the replayed samples are old: the stamp bound would drop every one of them; and a lockstep
# run's observer joined its plant's lockstep, which a replay has not
FORCED = {'max_stamp_offset': 0.0, 'max_future_stamp': 0.0, 'lockstep': False}
IDLE_TIMEOUT = 20.0  # [s] without a new estimate once the replay is done: the observer is stuck
CONNECT_TIMEOUT = 60.0  # [s] for the fresh observer to come up and match, each way
FINAL_REPORT_WAIT = 1.5  # [s] at most, after the last estimate, for the observer's counters


class DiagnoseError(Exception):
    """A one-line reason the diagnosis cannot run (exit status 2) or failed (1)."""

    def __init__(self, message: str, status: int = 2) -> None:
        super().__init__(message)
        self.status = status


def parse_sets(items: list[str]) -> dict:
    """NAME=VALUE pairs (VALUE as YAML: 2.0, [1, 2], certified) into a dict."""
    out = {}
    for item in items or ():
        name, sep, text = item.partition('=')
        if not sep or not name:
            raise DiagnoseError(f'--set {item!r}: expected NAME=VALUE')
        out[name.strip()] = yaml.safe_load(text)
    return out


def observer_params(bag: Path, params_file: Path | None, sets: dict) -> tuple[dict, Path]:
    """The observer's parameters: the run's (or `params_file`'s), then `sets`, then FORCED;
    checked against the observer's spec (DiagnoseError naming the parameter)."""
    from fault_observer.params import SPEC
    from ftc_common.paramspec import ParamError
    path = params_file or bag.parent / 'params' / 'fault_observer.yaml'
    if not path.is_file():
        raise DiagnoseError(f'no observer parameters at {path}: pass --params FILE (a '
                            'fault_observer params file)')
    try:
        doc = yaml.safe_load(path.read_text()) or {}
        params = dict(doc['fault_observer']['ros__parameters'])
    except (yaml.YAMLError, KeyError, TypeError) as exc:
        raise DiagnoseError(f'{path}: not a fault_observer params file ({exc})') from exc
    params.pop('use_sim_time', None)
    params.update(sets)
    params.update(FORCED)
    try:
        SPEC.resolve(params)
    except ParamError as exc:
        raise DiagnoseError(f'--set: {exc}') from exc
    return params, path


def lockstep_estimates(params: dict, samples: list[bytes]) -> tuple[np.ndarray, np.ndarray]:
    """(stamps [ns], N f_hat per joint) of the observer the node runs, run here on the same
    serialized samples in their order: what a lockstep re-run of it gives."""
    from fault_observer.params import SPEC
    from fault_observer.runtime import ObserverRuntime
    from ftc_common.joint_state import parse_joint_state_cdr
    p = SPEC.resolve(params)
    runtime = ObserverRuntime(p)
    names = list(p['joint_names'])
    stamps, values = [], []
    for raw in samples:
        parsed = parse_joint_state_cdr(raw, names)  # the node's reader (a raw subscription)
        if isinstance(parsed, str) or runtime.on_sample(parsed[0] * 1e-9, parsed[1],
                                                        parsed[2], now=None):
            continue
        stamps.append(parsed[0])
        values.append(runtime.N @ runtime.observer.f_hat)
    return np.array(stamps, np.int64), np.array(values).reshape(len(values), -1)


def _series(reader, topic: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(stamps [ns], effort) of a JointState topic of an open bag, or None."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from ftc_common.stamps import stamp_to_ns
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        return None
    stamps, values = [], []
    for _, _, raw in reader.messages(connections=conns):
        msg = deserialize_message(bytes(raw), JointState)
        stamps.append(stamp_to_ns(msg.header.stamp))
        values.append(list(msg.effort))
    return np.array(stamps, np.int64), np.array(values, float)


def _recorded_estimate(reader, params: dict) -> tuple[np.ndarray, np.ndarray] | None:
    """The run's N f_hat per joint: its fault_estimate topic, or N times its /fault_observer/
    fault in an older bag (f_hat; recorded whenever the observer ran, also beside another
    fault source)."""
    from fault_observer.params import SPEC
    series = _series(reader, ESTIMATE)
    if series is not None:
        return series
    series = _series(reader, OLD_ESTIMATE)
    if series is None:
        return None
    N = np.reshape(SPEC.resolve(params)['fault_distribution'], (2, -1))
    return series[0], series[1][:, :N.shape[1]] @ N.T


def compare(stamps: np.ndarray, f: np.ndarray, other: tuple | None, at_or_before=False):
    """Max and RMS of |f - other| [N m] per joint at the stamps both have (`at_or_before`:
    other's newest value at or before each stamp, for the truth on its own grid)."""
    if other is None or len(stamps) == 0 or len(other[0]) == 0:
        return None
    o_stamps, o_values = other
    if at_or_before:
        idx = np.searchsorted(o_stamps, stamps, side='right') - 1
        ok = idx >= 0
        diff = f[ok] - o_values[idx[ok]][:, :f.shape[1]]
    else:
        _, i, j = np.intersect1d(stamps, o_stamps, return_indices=True)
        diff = f[i] - o_values[j][:, :f.shape[1]]
    if diff.size == 0:
        return None
    return {'samples': int(diff.shape[0]),
            'max': np.max(np.abs(diff), axis=0).tolist(),
            'rms': np.sqrt(np.mean(diff ** 2, axis=0)).tolist()}


class _Collector:
    """The fresh observer's outputs into a new bag, and its estimates and diagnostics."""

    def __init__(self, node, writer) -> None:
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import JointState

        from ftc_common.qos import LOSSLESS_QOS, OUTPUT_DEPTH
        from .bag import make_qos
        self._node, self._writer, self._lock = node, writer, threading.Lock()
        self._decode = partial(deserialize_message, message_type=JointState)
        self.estimates: list[tuple[int, list[float]]] = []
        self.diagnostics: dict = {}
        self.last_rx = time.monotonic()
        self.counts = Counter()
        offered = [make_qos(reliable=True, transient_local=False, depth=OUTPUT_DEPTH)]
        # the observer's output (the estimate and the residual, one message a sample)
        writer.add_topic(ESTIMATE, 'sensor_msgs/msg/JointState', offered)
        self._subs = [node.create_subscription(
            JointState, ESTIMATE, partial(self._on, ESTIMATE), LOSSLESS_QOS, raw=True)]
        from diagnostic_msgs.msg import DiagnosticArray
        writer.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', offered)
        self._decode_diag = partial(deserialize_message, message_type=DiagnosticArray)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100, raw=True)

    def connected(self) -> bool:
        """Every output topic's reader matched a writer (the observer's): its outputs are
        volatile, so an estimate published before that would never arrive."""
        return all(sub.get_publisher_count() >= 1 for sub in self._subs)

    def reported(self, samples: int) -> bool:
        """The observer's last /diagnostics accounts for `samples` samples or more (taken or
        dropped)."""
        d = self.diagnostics
        try:
            return int(d.get('samples', -1)) + int(d.get('dropped', 0)) >= samples
        except ValueError:
            return False

    def _on(self, topic: str, raw: bytes) -> None:
        from ftc_common.stamps import stamp_to_ns
        with self._lock:
            self._writer.write(topic, self._node.get_clock().now().nanoseconds, raw)
            self.counts[topic] += 1
            if topic == ESTIMATE:
                msg = self._decode(raw)
                self.estimates.append((stamp_to_ns(msg.header.stamp), list(msg.effort)))
                self.last_rx = time.monotonic()

    def _on_diag(self, raw: bytes) -> None:
        msg = self._decode_diag(raw)
        observer = [st for st in msg.status if st.name.startswith('fault_observer')]
        if not observer:
            return
        values = {kv.key: kv.value for kv in observer[-1].values}
        values['message'] = observer[-1].message
        with self._lock:
            self._writer.write('/diagnostics', self._node.get_clock().now().nanoseconds, raw)
        self.diagnostics = values  # last: reported() reads it from the main thread


def run(args) -> int:
    """`ftc-replay BAG --diagnose ...` (replay.main parses the arguments)."""
    import rclpy
    from rclpy.executors import MultiThreadedExecutor

    from ftc_analysis.bagdata import BagReadError
    from ftc_common.processes import node_executable, stop_process
    from ftc_common.qos import Settled
    from .bag import BagWriter
    from .replay import MissingTopics, ReplayNode, open_replay_bag
    import subprocess
    bag = Path(args.bag)
    sets = parse_sets(args.set)
    params, source = observer_params(bag, Path(args.params) if args.params else None, sets)
    out = Path(args.out) if args.out else bag.parent / 'diagnosis'
    if (out / 'bag').exists():
        raise DiagnoseError(f'{out / "bag"} exists: pass another --out')
    try:
        reader, conns = open_replay_bag(str(bag), [SAMPLES])
    except BagReadError as exc:
        raise DiagnoseError(f'cannot read {exc}', 1) from exc
    except MissingTopics as exc:
        raise DiagnoseError(f'not in the bag: {exc}') from exc
    try:
        samples = [bytes(raw) for _, _, raw in reader.messages(connections=conns)]
        recorded, truth = _recorded_estimate(reader, params), _series(reader, TRUE_FAULT)
    except BagReadError as exc:
        reader.close()
        raise DiagnoseError(f'cannot read {exc}', 1) from exc
    reference = lockstep_estimates(params, samples)
    (out / 'params').mkdir(parents=True, exist_ok=True)
    params_path = out / 'params' / 'fault_observer.yaml'
    params_path.write_text(yaml.safe_dump({'fault_observer': {'ros__parameters': params}},
                                          sort_keys=False))
    log_path = out / 'fault_observer.log'
    print(f'ftc-replay --diagnose: {len(samples)} samples of {bag} at x{args.rate:g} into a '
          f'fresh fault_observer ({source}'
          + ''.join(f', {k}={v}' for k, v in sets.items()) + ')', flush=True)
    with open(log_path, 'w') as log:
        observer = subprocess.Popen(
            [node_executable('fault_observer', 'observer_node'), '--ros-args',
             '--params-file', str(params_path), '-p', 'use_sim_time:=false'],
            stdout=log, stderr=subprocess.STDOUT)
    writer = BagWriter(out / 'bag')
    rclpy.init()
    executor = MultiThreadedExecutor(num_threads=2)
    status = 0
    try:
        sink = rclpy.create_node('diagnose_recorder')
        collector = _Collector(sink, writer)
        executor.add_node(sink)
        # the observer up and connected both ways, each match held for MATCH_SETTLE, before
        # the first sample goes out: its outputs to the collector, then its samples reader to
        # the replay (not spun yet: it sends nothing)
        replay = ReplayNode(reader, conns, Namespace(
            rate=args.rate, loop=False, start_offset=0.0, clock=None, wait_for_subscribers=1,
            delay=0.0, wait_for_all_acked=1000.0))
        for settled, what in ((Settled(collector.connected), 'published its estimates'),
                              (Settled(replay.matched), 'subscribed to the samples')):
            deadline = time.monotonic() + CONNECT_TIMEOUT
            while not settled():
                executor.spin_once(timeout_sec=0.1)
                _check_observer(observer, log_path)
                if time.monotonic() > deadline:
                    raise DiagnoseError(f'the observer never {what}', 1)
        executor.add_node(replay)
        while not replay.finished.done():
            executor.spin_once(timeout_sec=0.1)
            _check_observer(observer, log_path)
        replay.wait_all_acked()
        collector.last_rx = time.monotonic()
        while len(collector.estimates) < len(samples) and \
                time.monotonic() - collector.last_rx < IDLE_TIMEOUT:
            executor.spin_once(timeout_sec=0.1)
        # the observer's final counters: its first report that has seen every sample
        end = time.monotonic() + FINAL_REPORT_WAIT
        while time.monotonic() < end and not collector.reported(len(samples)):
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.shutdown()
        rclpy.try_shutdown()
        stop_process(observer)
        writer.close()
        reader.close()
    est = collector.estimates
    stamps = np.array([s for s, _ in est], np.int64)
    f = np.array([e for _, e in est], float).reshape(len(est), -1)
    same = (len(stamps) == len(reference[0]) and np.array_equal(stamps, reference[0])
            and np.array_equal(f, reference[1]))
    report = {
        'bag': str(bag), 'params': str(source), 'set': sets,
        'rate': args.rate, 'samples': len(samples), 'estimates': len(est),
        'observer': collector.diagnostics,
        'equal_to_lockstep_rerun': bool(same),
        'against_lockstep_rerun': compare(stamps, f, reference),
        'against_recorded': compare(stamps, f, recorded),
        'recorded_against_truth': (None if recorded is None else
                                   compare(recorded[0], recorded[1], truth, True)),
        'against_truth': compare(stamps, f, truth, True),
        'new_bag': str(out / 'bag'),
    }
    (out / 'diagnosis.json').write_text(json.dumps(report, indent=2))
    print(format_report(report), flush=True)
    if len(est) < len(samples):
        status = 1
    return status


def _check_observer(observer, log_path: Path) -> None:
    if observer.poll() is not None:
        raise DiagnoseError(f'the observer exited ({observer.returncode}): '
                            f'{_last_line(log_path)}', 1)


def _last_line(path: Path) -> str:
    lines = [line for line in path.read_text(errors='replace').splitlines() if line.strip()]
    return lines[-1] if lines else '(no output)'


def _fmt(cmp: dict | None) -> str:
    if cmp is None:
        return 'not in the bag'
    mx = ' / '.join(f'{v:.3g}' for v in cmp['max'])
    rms = ' / '.join(f'{v:.3g}' for v in cmp['rms'])
    return f'max {mx}, RMS {rms} N m over {cmp["samples"]} samples'


def format_report(r: dict) -> str:
    obs = r['observer']
    missing = r['samples'] - r['estimates']
    lines = [f"  samples diagnosed   {r['estimates']} of {r['samples']}"
             + ('' if not missing else
                f" ({missing} missing; the observer dropped {obs.get('dropped', '?')}: "
                f"{obs.get('last_drop_reason') or obs.get('message', '')})"),
             '  lockstep re-run     ' + ('equal, to the bit' if r['equal_to_lockstep_rerun']
                                         else 'DIFFERENT: '
                                         + _fmt(r['against_lockstep_rerun'])),
             '  vs recorded         ' + _fmt(r['against_recorded']),
             '  vs the true fault   ' + _fmt(r['against_truth'])
             + ('' if r['recorded_against_truth'] is None else
                f" (the recorded estimate: {_fmt(r['recorded_against_truth'])})"),
             f"  new bag             {r['new_bag']}"]
    return '\n'.join(lines)
