"""A recorded run, read from its rosbag2 bag with rosbags (no ROS): time series as arrays.

Stamps are the header stamps (the sample times); log times are the recorder's receive times;
both are given from plant time 0. Units: s, rad, rad/s, N m.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


class BagReadError(RuntimeError):
    """A bag that cannot be read (missing, corrupt, truncated), in one line."""


@dataclass
class Series:
    stamp: np.ndarray                 # header stamps [s]
    log: np.ndarray                   # receive times [s]
    position: np.ndarray | None = None
    velocity: np.ndarray | None = None
    effort: np.ndarray | None = None


@dataclass
class RunData:
    path: Path
    topics: dict[str, Series] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    diagnostics: dict[str, dict[str, str]] = field(default_factory=dict)  # last per status
    duration: float = 0.0
    size_bytes: int = 0
    origin: float = 0.0  # ROS time of plant time 0 [s]; subtracted from every stamp

    def get(self, topic: str) -> Series | None:
        return self.topics.get(topic)


JOINT_STATE = 'sensor_msgs/msg/JointState'


def _stack(rows: list, width: int | None) -> np.ndarray | None:
    if not rows or width is None:
        return None
    out = np.full((len(rows), width), np.nan)
    for i, r in enumerate(rows):
        n = min(len(r), width)
        out[i, :n] = r[:n]
    return out


def read_run(bag_dir: str | Path, progress=None) -> RunData:
    """Every JointState topic as a Series, and the last /diagnostics values per status name.
    `progress(fraction)` is called every ~5 % of the messages."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    bag_dir = Path(bag_dir)
    if not (bag_dir / 'metadata.yaml').exists():
        hint = (' (no metadata.yaml: was the recorder killed? try ftc-bag recover)'
                if any(bag_dir.glob('*.mcap')) else '')
        raise BagReadError(f'{bag_dir}: not a bag directory{hint}')
    store = get_typestore(Stores.ROS2_JAZZY)
    run = RunData(bag_dir)
    run.size_bytes = sum(f.stat().st_size for f in bag_dir.iterdir() if f.is_file())
    rows: dict[str, dict[str, list]] = {}
    try:
        with Reader(bag_dir) as reader:
            total = max(reader.message_count, 1)
            run.duration = reader.duration * 1e-9
            conns = [c for c in reader.connections
                     if c.msgtype in (JOINT_STATE, 'diagnostic_msgs/msg/DiagnosticArray')]
            done, next_report = 0, 0.05
            for conn, log_ns, raw in reader.messages(connections=conns):
                done += 1
                run.counts[conn.topic] = run.counts.get(conn.topic, 0) + 1
                msg = store.deserialize_cdr(raw, conn.msgtype)
                if conn.msgtype == JOINT_STATE:
                    r = rows.setdefault(conn.topic, {'stamp': [], 'log': [], 'position': [],
                                                     'velocity': [], 'effort': []})
                    r['stamp'].append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
                    r['log'].append(log_ns * 1e-9)
                    r['position'].append(msg.position)
                    r['velocity'].append(msg.velocity)
                    r['effort'].append(msg.effort)
                else:
                    for st in msg.status:
                        run.diagnostics[st.name] = {kv.key: kv.value for kv in st.values}
                        run.diagnostics[st.name]['_message'] = st.message
                if progress is not None and done >= next_report * total:
                    progress(done / total)
                    next_report += 0.05
    except BagReadError:
        raise
    except Exception as exc:  # noqa: BLE001 - rosbags/mcap raise many types on bad files
        raise BagReadError(f'{bag_dir}: unreadable bag ({type(exc).__name__}: {exc})') from exc
    # plant time 0: 0 in sim time; on the wall clock the plant reports its start stamp
    start = run.diagnostics.get('manip_plant: physics', {}).get('start_stamp_ns', '0')
    try:
        run.origin = int(float(start)) * 1e-9
    except ValueError:
        run.origin = 0.0
    for topic, r in rows.items():
        r['stamp'] = [v - run.origin for v in r['stamp']]
        r['log'] = [v - run.origin for v in r['log']]
        widths = {k: max((len(v) for v in r[k]), default=0) for k in
                  ('position', 'velocity', 'effort')}
        run.topics[topic] = Series(
            np.array(r['stamp']), np.array(r['log']),
            *(_stack(r[k], widths[k] or None) for k in ('position', 'velocity', 'effort')))
    return run
