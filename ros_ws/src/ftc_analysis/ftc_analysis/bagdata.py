"""A recorded run, read from its rosbag2 bag with rosbags (no ROS): time series as arrays.

Stamps are the header stamps (the sample times); log times are the recorder's receive times;
both are given from plant time 0. Units: s, rad, rad/s, N m.

Every tool reads bags through `open_bag`, which refuses a damaged bag with one `BagReadError`
line instead of reading it silently: the MCAP's structure (magic, footer, Data End), its data
section and summary CRCs where the writer put them (ftc_bringup.bag.BagWriter does; bags of
rosbags' own writer have none, and rosbags checks chunk CRCs only when they are non-zero), and
metadata.yaml against the MCAP's own index (topics, types, QoS, counts, times: rosbags takes
them from metadata.yaml and silently skips what does not match). Reading all messages checks
their number against the index.
"""
from __future__ import annotations

import math
import struct
import zlib
from collections import Counter
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

MCAP_MAGIC = b'\x89MCAP0\r\n'
_FOOTER_LEN = 1 + 8 + 8 + 8 + 4     # opcode, length, summary_start, summary_offset_start, crc
_DATA_END_LEN = 1 + 8 + 4           # opcode, length, data_section_crc
_BLOCK = 1 << 20
RECOVER_HINT = 'ftc-bag recover BAG salvages what is intact'
REBUILD_HINT = 'ftc-bag recover BAG rebuilds it from the MCAP'


def one_line(text: object, limit: int = 400) -> str:
    """`text` on one line (library messages span several), at most `limit` characters."""
    line = ' '.join(str(text).split())
    return line if len(line) <= limit else line[:limit - 3] + '...'


class BagReadError(RuntimeError):
    """A bag that cannot be read (missing, corrupt, truncated), in one line."""

    def __init__(self, message: object) -> None:
        super().__init__(one_line(message))


@dataclass(frozen=True)
class McapCheck:
    """What `check_mcap` verified in one file."""

    path: Path
    size: int
    data_crc: bool      # a data section CRC was there and matched
    summary_crc: bool   # a summary CRC was there and matched
    has_summary: bool

    @property
    def crc_verified(self) -> bool:
        return self.data_crc and self.summary_crc


def _crc_of(f, start: int, end: int, crc: int = 0) -> int:
    f.seek(start)
    left = end - start
    while left > 0:
        block = f.read(min(_BLOCK, left))
        if not block:
            break
        crc = zlib.crc32(block, crc)
        left -= len(block)
    return crc


def check_mcap(path: str | Path, *, data: bool = True) -> McapCheck:
    """Verify an MCAP file's frame (magic at both ends, footer, the Data End record before the
    summary) and, where they are non-zero, its summary CRC and (with `data`, reading the whole
    file) its data section CRC. Raises BagReadError naming what is damaged."""
    path = Path(path)
    try:
        with open(path, 'rb') as f:
            size = f.seek(0, 2)
            if size == 0:
                raise BagReadError(f'{path}: empty file')
            f.seek(0)
            if f.read(8) != MCAP_MAGIC:
                raise BagReadError(f'{path}: not an MCAP file (bad magic at the start); '
                                   f'{RECOVER_HINT}')
            footer_pos = size - 8 - _FOOTER_LEN
            if footer_pos < 8 + _DATA_END_LEN:
                raise BagReadError(f'{path}: truncated ({size} bytes, no footer); '
                                   f'{RECOVER_HINT}')
            f.seek(footer_pos)
            tail = f.read(_FOOTER_LEN + 8)
            if tail[-8:] != MCAP_MAGIC:
                raise BagReadError(f'{path}: truncated or damaged at the end (no closing '
                                   f'magic: was the writer killed?); {RECOVER_HINT}')
            opcode, length, summary_start, summary_offset, summary_crc = struct.unpack(
                '<BQQQI', tail[:_FOOTER_LEN])
            if opcode != 0x02 or length != 20:
                raise BagReadError(f'{path}: damaged footer; {RECOVER_HINT}')
            if summary_start and not 8 + _DATA_END_LEN <= summary_start <= footer_pos:
                raise BagReadError(f'{path}: damaged footer (summary offset {summary_start} '
                                   f'outside the file); {RECOVER_HINT}')
            if summary_offset and not (summary_start or 8) <= summary_offset <= footer_pos:
                raise BagReadError(f'{path}: damaged footer (summary offset section at '
                                   f'{summary_offset}); {RECOVER_HINT}')
            data_end = (summary_start or footer_pos) - _DATA_END_LEN
            f.seek(data_end)
            opcode, length, data_crc = struct.unpack('<BQI', f.read(_DATA_END_LEN))
            if opcode != 0x0F or length != 4:
                raise BagReadError(f'{path}: damaged (no Data End record before the '
                                   f'summary); {RECOVER_HINT}')
            if summary_crc:
                crc = _crc_of(f, summary_start or footer_pos, footer_pos)
                crc = zlib.crc32(tail[:_FOOTER_LEN - 4], crc)
                if crc != summary_crc:
                    raise BagReadError(f'{path}: summary CRC mismatch (the index is '
                                       f'damaged); {RECOVER_HINT}')
            if data and data_crc and _crc_of(f, 0, data_end) != data_crc:
                raise BagReadError(f'{path}: data CRC mismatch (corrupt records); '
                                   f'{RECOVER_HINT}')
    except OSError as exc:
        raise BagReadError(f'{path}: cannot read: {exc.strerror or exc}') from exc
    return McapCheck(path, size, bool(data and data_crc), bool(summary_crc),
                     bool(summary_start))


def _load_metadata(path: Path, hint: str) -> dict:
    """The rosbag2_bagfile_information mapping of metadata.yaml (rosbags parses it again)."""
    import yaml
    try:
        text = path.read_bytes()
        if not text.strip():
            raise BagReadError(f'{path}: empty file{hint}')
        info = yaml.load(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))
    except OSError as exc:
        raise BagReadError(f'{path}: cannot read: {exc.strerror or exc}') from exc
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f', line {mark.line + 1}' if mark is not None else ''
        raise BagReadError(f"{path}: not valid YAML ({getattr(exc, 'problem', None) or exc}"
                           f'{where}){hint}') from exc
    except ValueError as exc:  # bytes that are not UTF-8
        raise BagReadError(f'{path}: not valid YAML ({exc}){hint}') from exc
    if not isinstance(info, dict) or not isinstance(
            info.get('rosbag2_bagfile_information'), dict):
        raise BagReadError(f'{path}: not rosbag2 metadata (no rosbag2_bagfile_information)'
                           f'{hint}')
    return info['rosbag2_bagfile_information']


def _conn_key(conn) -> tuple[str, str, str]:
    """What rosbags matches a metadata.yaml topic to an MCAP channel by."""
    return conn.topic, conn.msgtype, repr(conn.ext)


class BagReader:
    """A rosbag2 bag directory opened with rosbags after `check_mcap` of its files and a
    comparison of metadata.yaml with the MCAP index. Use as a context manager; `messages()`
    yields (connection, log time ns, raw CDR bytes) like rosbags' Reader and raises
    BagReadError, never a library exception, on a damaged bag."""

    def __init__(self, path: str | Path, *, verify_data: bool = True) -> None:
        self.path = Path(path)
        self.verify_data = verify_data
        self.checks: list[McapCheck] = []
        self.info: dict = {}
        self._reader = None

    def __enter__(self) -> BagReader:
        if self._reader is None:
            self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def open(self) -> None:
        from rosbags.rosbag2 import Reader
        bag_dir = self.path
        if not bag_dir.exists():
            raise BagReadError(f'{bag_dir}: no such file or directory')
        if not bag_dir.is_dir():
            raise BagReadError(f'{bag_dir}: not a bag directory (a rosbag2 bag is a directory '
                               f'with metadata.yaml)')
        files = sorted(bag_dir.glob('*.mcap'))
        if not (bag_dir / 'metadata.yaml').exists():
            hint = (' (no metadata.yaml: was the recorder killed? try ftc-bag recover)'
                    if files else '')
            raise BagReadError(f'{bag_dir}: not a bag directory{hint}')
        self.checks = [check_mcap(f, data=self.verify_data) for f in files]
        hint = f'; {RECOVER_HINT}' if files else ''
        self.info = _load_metadata(bag_dir / 'metadata.yaml',
                                   f'; {REBUILD_HINT}' if files else '')
        try:
            reader = Reader(bag_dir)
            reader.open()
        except Exception as exc:  # noqa: BLE001 - rosbags raises many types on bad files
            raise BagReadError(f'{bag_dir}: unreadable bag ({type(exc).__name__}: {exc})'
                               f'{hint}') from exc
        self._reader = reader
        try:
            self._compare_metadata()
        except BaseException:
            self.close()
            raise

    def _compare_metadata(self) -> None:
        """metadata.yaml must describe what the MCAP holds: rosbags reads topics, counts and
        times from it and silently skips channels that do not match."""
        r = self._reader
        where = f'{self.path}/metadata.yaml does not match the MCAP index'
        hint = REBUILD_HINT
        numbers = [r.message_count, r.start_time, r.end_time, *(c.msgcount for c in r.connections)]
        if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in numbers):
            raise BagReadError(f'{where} (counts and times must be whole nanoseconds); {hint}')
        storages = list(getattr(r.storage, 'storages', []))
        in_yaml: Counter = Counter()
        in_mcap: Counter = Counter()
        for c in r.connections:
            in_yaml[_conn_key(c)] += c.msgcount
        for s in storages:
            for c in s.connections:
                in_mcap[_conn_key(c)] += c.msgcount
        in_yaml, in_mcap = +in_yaml, +in_mcap  # drop topics without messages
        if in_yaml != in_mcap:
            diff = sorted({str(k[0]) for k in in_yaml.keys() ^ in_mcap.keys()}
                          | {str(k[0]) for k in in_yaml.keys() & in_mcap.keys()
                             if in_yaml[k] != in_mcap[k]})
            raise BagReadError(f"{where} (topics, types, QoS or counts of "
                               f"{', '.join(diff)}); {hint}")
        total = sum(s.metadata.message_count for s in storages)
        if r.message_count != total:
            raise BagReadError(f'{where} ({r.message_count} messages in metadata.yaml, '
                               f'{total} in the MCAP); {hint}')
        if total and (r.start_time != min(s.metadata.start_time for s in storages)
                      or r.end_time != max(s.metadata.end_time for s in storages)):
            raise BagReadError(f'{where} (start or duration); {hint}')

    def close(self) -> None:
        reader, self._reader = self._reader, None
        if reader is not None:
            try:
                reader.close()
            except Exception:  # noqa: BLE001,S110 - closing a damaged bag: nothing to report
                pass

    def _open_reader(self):
        if self._reader is None:
            raise BagReadError(f'{self.path}: bag is not open')
        return self._reader

    @property
    def connections(self) -> list:
        return self._open_reader().connections

    @property
    def message_count(self) -> int:
        return self._open_reader().message_count

    @property
    def start_time(self) -> int:
        """Log time of the first message [ns] (2**63 - 1 without messages)."""
        return self._open_reader().start_time

    @property
    def end_time(self) -> int:
        """One past the log time of the last message [ns] (rosbags' convention)."""
        return self._open_reader().end_time

    @property
    def duration(self) -> int:
        """Last log time minus first [ns], as `ros2 bag info` gives it."""
        r = self._open_reader()
        return r.end_time - 1 - r.start_time if r.message_count else 0

    @property
    def ros_distro(self) -> str | None:
        return self._open_reader().ros_distro

    @property
    def crc_verified(self) -> bool:
        return bool(self.checks) and all(c.crc_verified for c in self.checks)

    def messages(self, connections=(), start: int | None = None, stop: int | None = None):
        """(connection, log time ns, raw bytes) in log time order. Reading a whole bag (no
        `start` after the first message, no `stop`) also checks every count against the
        index, so messages the index does not reach are an error, not a silent loss."""
        reader = self._open_reader()
        conns = list(connections) or list(reader.connections)
        whole = (start is None or start <= reader.start_time) and stop is None
        got: Counter = Counter()
        try:
            it = reader.messages(connections=conns, start=start, stop=stop)
            for item in it:
                got[item[0].id] += 1
                yield item
        except BagReadError:
            raise
        except Exception as exc:  # noqa: BLE001 - rosbags/mcap raise many types on bad files
            raise BagReadError(f'{self.path}: unreadable bag ({type(exc).__name__}: {exc}); '
                               f'{RECOVER_HINT}') from exc
        if whole:
            wrong = [f'{c.topic}: {got[c.id]} read, {c.msgcount} indexed' for c in conns
                     if got[c.id] != c.msgcount]
            if wrong:
                raise BagReadError(f"{self.path}: damaged index ({'; '.join(wrong)}); "
                                   f'{RECOVER_HINT}')


def open_bag(path: str | Path, *, verify_data: bool = True) -> BagReader:
    """An open BagReader (close it, or use `with open_bag(p) as bag:`)."""
    bag = BagReader(path, verify_data=verify_data)
    bag.open()
    return bag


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
    # DiagnosticArray topics other than /diagnostics (events, as the observer's step
    # diagnoses): per topic, (stamp [s], status name, message, key-values) of each status
    events: dict[str, list[tuple[float, str, str, dict[str, str]]]] = field(
        default_factory=dict)
    # per status: (log time [s], process CPU [s], steady clock [s]) of every /diagnostics
    cpu: dict[str, list[tuple[float, float, float]]] = field(default_factory=dict)
    duration: float = 0.0
    size_bytes: int = 0
    origin: float = 0.0  # ROS time of plant time 0 [s]; subtracted from every stamp

    def get(self, topic: str) -> Series | None:
        return self.topics.get(topic)

    def arm_state(self) -> Series | None:
        """The arm's true joint states: /plant/true_joint_states when the plant's sensors were
        not exact (/joint_states then holds what they read), else /joint_states."""
        return self.topics.get(TRUE_STATE) or self.topics.get('/joint_states')

    def estimate(self) -> Series | None:
        """The observer's estimate as torque per joint (effort = N f_hat [N m], position = the
        residual [rad]), beside the truth's N f on TRUE_FAULT. A bag that holds f_hat itself on
        /fault_observer/fault instead gives that: with the default N = [1, 1]^T its effort is
        the same per joint."""
        return self.topics.get(ESTIMATE) or self.topics.get(OLD_ESTIMATE)


JOINT_STATE = 'sensor_msgs/msg/JointState'
TRUE_STATE = '/plant/true_joint_states'  # the plant's truth beside its sensors' reading
ESTIMATE = '/fault_observer/fault_estimate'  # N f_hat per joint, and the residual
OLD_ESTIMATE = '/fault_observer/fault'  # f_hat itself, in bags recorded before ESTIMATE
TRUE_FAULT = '/plant/true_fault'  # N f per joint
def decode_cdr(store, raw, msgtype: str):
    """A CDR payload decoded with the rosbags typestore `store`, as rclpy decodes it. Fast DDS
    sizes a payload by its worst case, so each empty sequence may leave up to 4 bytes, of
    whatever its buffer held, after the message (a JointState without effort, as many
    joint-state drivers publish: 4 bytes; all fields empty: 8). rosbags' end check refuses them
    ('CDR message size mismatch'); rclpy's decoder ignores them. Here they are accepted when
    the decoded message has empty sequences at its top level to account for them, at most 4
    bytes each beyond its own serialized size; anything else rosbags refuses is raised (a
    sequence length damaged to fewer values leaves 8 bytes or more a value)."""
    from rosbags.serde import SerdeError
    try:
        return store.deserialize_cdr(raw, msgtype)
    except SerdeError as exc:
        if 'size mismatch' not in str(exc):
            raise
        first = exc
    for cut in (4, 8, 12, 16):  # rosbags' check leaves 3 bytes of slack: 4 at a time
        if cut >= len(raw) - 4:
            break
        try:
            msg = store.deserialize_cdr(raw[:len(raw) - cut], msgtype)
        except SerdeError as exc:
            if 'size mismatch' in str(exc):
                continue
            break
        except Exception:  # noqa: BLE001 - the cut reached into the message itself
            break
        empty = sum(1 for f in fields(msg)
                    if _is_sequence(v := getattr(msg, f.name)) and len(v) == 0)
        extra = len(raw) - len(store.serialize_cdr(msg, msgtype))
        if 0 < extra <= 4 * empty:
            return msg
        break
    raise first


def _is_sequence(value) -> bool:
    return isinstance(value, (list, np.ndarray))


def _stack(rows: list, width: int | None) -> np.ndarray | None:
    if not rows or width is None:
        return None
    out = np.full((len(rows), width), np.nan)
    for i, r in enumerate(rows):
        n = min(len(r), width)
        out[i, :n] = r[:n]
    return out


def _size(bag_dir: Path) -> int:
    try:
        return sum(f.stat().st_size for f in bag_dir.iterdir() if f.is_file())
    except OSError:
        return 0


def _read_into(run: RunData, rows: dict, store, progress) -> None:
    with open_bag(run.path) as reader:
        run.size_bytes = _size(run.path)
        total = max(reader.message_count, 1)
        run.duration = reader.duration * 1e-9
        conns = [c for c in reader.connections
                 if c.msgtype in (JOINT_STATE, 'diagnostic_msgs/msg/DiagnosticArray')]
        done, next_report = 0, 0.05
        for conn, log_ns, raw in reader.messages(connections=conns):
            done += 1
            run.counts[conn.topic] = run.counts.get(conn.topic, 0) + 1
            try:
                msg = decode_cdr(store, raw, conn.msgtype)
            except Exception as exc:  # noqa: BLE001 - a payload rosbags cannot decode
                raise BagReadError(f'{run.path}: a {conn.topic} message at {log_ns} ns does not '
                                   f'decode as {conn.msgtype} ({type(exc).__name__}: {exc}); '
                                   f'{RECOVER_HINT}') from exc
            if conn.msgtype == JOINT_STATE:
                r = rows.setdefault(conn.topic, {'stamp': [], 'log': [], 'position': [],
                                                 'velocity': [], 'effort': []})
                r['stamp'].append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
                r['log'].append(log_ns * 1e-9)
                r['position'].append(msg.position)
                r['velocity'].append(msg.velocity)
                r['effort'].append(msg.effort)
            elif conn.topic != '/diagnostics':
                stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                run.events.setdefault(conn.topic, []).extend(
                    (stamp, st.name, st.message, {kv.key: kv.value for kv in st.values})
                    for st in msg.status)
            else:
                for st in msg.status:
                    values = run.diagnostics[st.name] = {kv.key: kv.value for kv in st.values}
                    values['_message'] = st.message
                    try:
                        point = (log_ns * 1e-9, float(values['process_cpu_s']),
                                 float(values['steady_s']))
                    except (KeyError, ValueError):
                        continue  # a bag from before these were published, or garbled
                    run.cpu.setdefault(st.name, []).append(point)
            if progress is not None and done >= next_report * total:
                progress(done / total)
                next_report += 0.05


def read_run(bag_dir: str | Path, progress=None) -> RunData:
    """Every JointState topic as a Series, the last /diagnostics values per status name, and
    the statuses of other DiagnosticArray topics as events.
    `progress(fraction)` is called every ~5 % of the messages."""
    from rosbags.typesys import Stores, get_typestore

    bag_dir = Path(bag_dir)
    store = get_typestore(Stores.ROS2_JAZZY)
    run = RunData(bag_dir)
    rows: dict[str, dict[str, list]] = {}
    try:
        _read_into(run, rows, store, progress)
    except BagReadError:
        raise
    except Exception as exc:  # noqa: BLE001 - never a traceback for what a bag holds
        raise BagReadError(f'{bag_dir}: unreadable bag ({type(exc).__name__}: {exc}); '
                           f'{RECOVER_HINT}') from exc
    # plant time 0: 0 in sim time; on the wall clock the plant reports its start stamp
    start = run.diagnostics.get('manip_plant: physics', {}).get('start_stamp_ns', '0')
    try:
        run.origin = int(float(start)) * 1e-9
    except (ValueError, OverflowError):
        run.origin = 0.0
    run.cpu = {name: [(t - run.origin, c, w) for t, c, w in points]
               for name, points in run.cpu.items()}
    run.events = {topic: [(t - run.origin, *rest) for t, *rest in events]
                  for topic, events in run.events.items()}
    for topic, r in rows.items():
        r['stamp'] = [v - run.origin for v in r['stamp']]
        r['log'] = [v - run.origin for v in r['log']]
        widths = {k: max((len(v) for v in r[k]), default=0) for k in
                  ('position', 'velocity', 'effort')}
        run.topics[topic] = Series(
            np.array(r['stamp']), np.array(r['log']),
            *(_stack(r[k], widths[k] or None) for k in ('position', 'velocity', 'effort')))
    return run


def cpu_shares(run: RunData, t0: float = -math.inf, t1: float = math.inf) -> dict[str, float]:
    """Each node's CPU share (1.0 = one core) between its first and last /diagnostics logged
    in [t0, t1] (plant time [s]), from the process CPU time and steady clock every status
    carries (ftc_common.diagnostics); statuses with fewer than two such points are left out."""
    shares = {}
    for name, points in run.cpu.items():
        inside = [p for p in points if t0 <= p[0] <= t1]
        if len(inside) >= 2 and inside[-1][2] > inside[0][2]:
            shares[name] = (inside[-1][1] - inside[0][1]) / (inside[-1][2] - inside[0][2])
    return shares
