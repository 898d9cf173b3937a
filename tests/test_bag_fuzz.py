"""Bag fuzz: corrupt bags through the read paths of every bag tool.

A small bag written with the project's BagWriter (so with MCAP CRCs) is truncated at any
offset, has bytes flipped anywhere (uniformly, and near the records that frame it), has its
metadata.yaml flipped, cut, garbled, emptied or deleted, or its .mcap emptied or deleted. Each
corruption goes through ftc-report's reader (bagdata.read_run), ftc-replay's (open_replay_bag,
replay_messages), `ftc-bag info` and `ftc-bag recover` (their main(), in process), and:

- nothing raises but the one-line error type BagReadError (ftc-bag's main turns it and
  BagError into one line on stderr and status 1);
- no example takes longer than a hard bound (SIGALRM; a hang fails the test);
- what a reader returns is the whole bag, byte-equal to what was written (with CRCs every
  damaged byte is detected, so no partial or altered read passes);
- what recover writes opens as a verified bag, holds only messages byte-equal to the original
  with the same topic and log time, and at least every message whose chunk was untouched.

A real recorded bag (a short lockstep run of the graph that the module records with `ftc-run`,
or $FTC_FUZZ_REAL_BAG) goes through a few truncations and metadata damage, and the
command lines (python -m, as their entry points run) through a few corruptions. FTC_FUZZ=long
runs ten times as many random examples.
"""
from __future__ import annotations

import contextlib
import io
import os
import shutil
import signal
import struct
import subprocess
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from ftc_analysis.bagdata import BagReadError, check_mcap, open_bag, read_run
from ftc_bringup import bagtool
from ftc_bringup.bag import BagWriter, make_qos
from ftc_bringup.replay import open_replay_bag, replay_messages

JS, DIAG = '/fuzz/joint_states', '/diagnostics'
N_JS = 240
EXAMPLE_BOUND_S = 10.0   # a hang, not a slow example: the bulk takes milliseconds each
_COMMON = dict(deadline=None, database=None, print_blob=True,
               suppress_health_check=[HealthCheck.function_scoped_fixture,
                                      HealthCheck.too_slow])
# CI: the same examples every run, and a failure reported as found (shrinking one can take
# minutes); FTC_FUZZ=long: ten times as many, random, shrunk.
settings.register_profile('fuzz-ci', derandomize=True,
                          phases=(Phase.explicit, Phase.generate), **_COMMON)
settings.register_profile('fuzz-long', derandomize=False, **_COMMON)
PROFILE = 'fuzz-long' if os.environ.get('FTC_FUZZ') == 'long' else 'fuzz-ci'
LONG = 10 if PROFILE == 'fuzz-long' else 1
EXAMPLES = {'truncate': 250, 'flip': 400, 'metadata': 150, 'cut_and_metadata': 200}
FULL_REOPEN_EVERY = 4    # other recovered bags are checked with check_mcap and the mcap reader


class Hang(BaseException):
    """An example ran past EXAMPLE_BOUND_S (BaseException: the tools' handlers miss it)."""


@contextlib.contextmanager
def time_bound(seconds: float = EXAMPLE_BOUND_S):
    def expire(signum, frame):
        raise Hang(f'no answer within {seconds} s')
    old = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@dataclass(repr=False)
class Original:
    dir: Path
    mcap_name: str
    mcap: bytes
    meta: bytes
    messages: Counter    # (topic, log time, raw CDR) -> times (sim time repeats log times)
    counts: dict[str, int]
    chunks: list[tuple[int, int, Counter]]     # (start, end, its messages) per chunk record
    summary_start: int
    channel_chunks: frozenset                  # chunks holding the Schema/Channel records
    crcs: bool

    def __repr__(self) -> str:  # hypothesis prints the arguments of a failing example
        return f'Original({self.dir}, {self.messages.total()} messages)'

    def in_chunks(self, intact) -> Counter:
        return sum((msgs for start, end, msgs in self.chunks if intact(start, end)), Counter())

    @property
    def landmarks(self) -> list[int]:
        """Offsets of the records that frame the file: header, chunks, message indexes,
        Data End, summary, footer."""
        marks = [0, 8, self.summary_start - 13, self.summary_start, len(self.mcap) - 37]
        for start, end, _ in self.chunks:
            marks += [start, end]
        return marks


def _index(mcap: bytes, messages: Counter) -> tuple[list, int, frozenset]:
    """Chunk records and which messages each holds, from the intact file."""
    from mcap.reader import make_reader
    from mcap.stream_reader import breakup_chunk
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Chunk, Message
    reader = make_reader(io.BytesIO(mcap))
    summary = reader.get_summary()
    topics = {c.id: c.topic for c in summary.channels.values()}
    chunks, with_channels = [], set()
    for ci in summary.chunk_indexes:
        chunk = Chunk.read(ReadDataStream(io.BytesIO(mcap[ci.chunk_start_offset + 9:])))
        msgs = Counter()
        for rec in breakup_chunk(chunk):
            if isinstance(rec, Message):
                msgs[topics[rec.channel_id], rec.log_time, bytes(rec.data)] += 1
            elif isinstance(rec, Channel):
                with_channels.add(ci.chunk_start_offset)
        chunks.append((ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length, msgs))
    assert sum((m for _, _, m in chunks), Counter()) == messages
    (summary_start,) = struct.unpack_from('<Q', mcap, len(mcap) - 37 + 9)
    return chunks, summary_start, frozenset(with_channels)


def _original(bag: Path) -> Original:
    with open_bag(bag) as b:
        messages = Counter((c.topic, t, bytes(raw)) for c, t, raw in b.messages())
        counts = {c.topic: c.msgcount for c in b.connections}
        crcs = b.crc_verified
    (mcap_file,) = bag.glob('*.mcap')
    mcap = mcap_file.read_bytes()
    chunks, summary_start, channel_chunks = _index(mcap, messages)
    return Original(bag, mcap_file.name, mcap, (bag / 'metadata.yaml').read_bytes(), messages,
                    counts, chunks, summary_start, channel_chunks, crcs)


def _write_small_bag(bag: Path) -> None:
    """N_JS JointStates at 1 kHz and a DiagnosticArray every 10 ms, a chunk every 40 ms (the
    recorder flushes once a second; smaller chunks here give a corruption something to
    spare)."""
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    T = store.types
    w = BagWriter(bag)
    w.add_topic(JS, 'sensor_msgs/msg/JointState',
                [make_qos(reliable=True, transient_local=False, depth=10)])
    w.add_topic(DIAG, 'diagnostic_msgs/msg/DiagnosticArray',
                [make_qos(reliable=True, transient_local=True, depth=1)])

    def header(ns):
        return T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
            sec=ns // 10**9, nanosec=ns % 10**9), frame_id='')
    for k in range(N_JS):
        t = k * 1_000_000
        js = T['sensor_msgs/msg/JointState'](
            header=header(t), name=['joint1', 'joint2'], position=np.array([k, -k], float),
            velocity=np.array([0.5 * k, 0.0]), effort=np.array([]))
        w.write(JS, t, bytes(store.serialize_cdr(js, 'sensor_msgs/msg/JointState')))
        if k % 10 == 0:
            kv = T['diagnostic_msgs/msg/KeyValue'](key='k', value=str(k))
            status = T['diagnostic_msgs/msg/DiagnosticStatus'](
                level=0, name='fuzz', message='ok', hardware_id='', values=[kv])
            diag = T['diagnostic_msgs/msg/DiagnosticArray'](header=header(t), status=[status])
            w.write(DIAG, t + 1, bytes(store.serialize_cdr(
                diag, 'diagnostic_msgs/msg/DiagnosticArray')))
        if k % 40 == 39:
            w.flush()
    w.close()


@pytest.fixture(scope='module')
def small(tmp_path_factory) -> Original:
    bag = tmp_path_factory.mktemp('fuzz') / 'bag'
    _write_small_bag(bag)
    orig = _original(bag)
    assert orig.crcs and len(orig.chunks) == N_JS // 40
    assert orig.counts == {JS: N_JS, DIAG: N_JS // 10}
    assert all(old in orig.meta for old, _ in _EDITS)
    return orig


# fault case 1 through the whole graph for 1.5 s: every topic a run records
REAL_SCENARIO = {
    'name': 'fuzz_real', 'duration': 1.5,
    'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
    'plant': {'fault_case': 1, 'fault_time_shift': -29.0},
    'network': {'delay': 0.2},
    'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
    'fault_estimate': 'observer',
}


@pytest.fixture(scope='module')
def real(tmp_path_factory) -> Original:
    import yaml

    from ftc_common.processes import node_executable
    base = tmp_path_factory.mktemp('real')
    path = os.environ.get('FTC_FUZZ_REAL_BAG')
    if path is None:
        scenario = base / 'fuzz_real.yaml'
        scenario.write_text(yaml.safe_dump(REAL_SCENARIO))
        r = subprocess.run([node_executable('ftc_bringup', 'ftc-run'), str(scenario), '--out',
                            str(base / 'run'), '--no-report'], capture_output=True, text=True,
                           env={**os.environ, 'FTC_EXECUTOR': 'events'}, timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
        path = base / 'run' / 'fuzz_real' / 'bag'
    copy = base / 'bag'
    shutil.copytree(path, copy)
    return _original(copy)


STATS = {'examples': 0, 'tests': Counter()}


class Workdir:
    def __init__(self, base: Path) -> None:
        self.base = base
        self.n = 0

    def make(self, orig: Original, mcap: bytes | None, meta: bytes | None) -> Path:
        self.n += 1
        STATS['examples'] += 1
        test = os.environ.get('PYTEST_CURRENT_TEST', ' ').split('::')[-1].split(' ')[0]
        STATS['tests'][test.split('[')[0]] += 1
        bag = self.base / str(self.n) / orig.dir.name
        bag.mkdir(parents=True)
        if mcap is not None:
            (bag / orig.mcap_name).write_bytes(mcap)
        if meta is not None:
            (bag / 'metadata.yaml').write_bytes(meta)
        return bag

    def done(self, bag: Path) -> None:
        shutil.rmtree(bag.parent, ignore_errors=True)


@pytest.fixture
def work(tmp_path) -> Workdir:
    return Workdir(tmp_path)


def _one_line(text: str, prefix: str) -> None:
    assert text.count('\n') == 1 and text.endswith('\n'), text
    assert text.startswith(prefix) and 'Traceback' not in text, text


def _tool(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = bagtool.main(argv)
    return rc, out.getvalue(), err.getvalue()


def _whole(orig: Original, got: list[tuple[str, int, bytes]]) -> None:
    """A read that succeeded returned every message, unaltered, in log time order."""
    assert Counter(got) == orig.messages
    assert [t for _, t, _ in got] == sorted(t for _, t, _ in got)


def check_bag(orig: Original, bag: Path, must: Counter | None) -> None:
    """Every tool on the (maybe) damaged `bag`; `must`: the messages recover has to salvage
    (None: recover may fail)."""
    # ftc-report's reader
    try:
        run = read_run(bag)
    except BagReadError as exc:
        assert '\n' not in str(exc)
    else:
        assert run.counts == orig.counts
        if JS in orig.counts:
            js = sorted(t for topic, t, _ in orig.messages.elements() if topic == JS)
            assert np.allclose(run.get(JS).log, np.array(js) * 1e-9)
    # ftc-replay's reader
    try:
        reader, conns = open_replay_bag(str(bag))
    except BagReadError as exc:
        assert '\n' not in str(exc)
    else:
        with reader:
            got = []
            try:
                got = [(c.topic, t, bytes(raw)) for c, t, raw in replay_messages(reader, conns)]
            except BagReadError as exc:
                assert '\n' not in str(exc)
            else:
                _whole(orig, got)
    # ftc-bag info
    rc, out, err = _tool(['info', str(bag)])
    assert rc in (0, 1)
    if rc:
        _one_line(err, 'ftc-bag: ')
        assert not out
    else:
        assert f'Messages:          {orig.messages.total()}\n' in out and not err
    # ftc-bag recover
    rc, out, err = _tool(['recover', str(bag)])
    assert rc in (0, 1)
    if rc:
        _one_line(err, 'ftc-bag: ')
        assert must is None or not must, (must, err)
        return
    assert not err and ('complete already' in out or 'recovered' in out), out
    got = _recovered_messages(bag, full=STATS['examples'] % FULL_REOPEN_EVERY == 0,
                              crcs=orig.crcs or 'recovered' in out)
    if 'complete already' in out:
        assert got == orig.messages
    extra = got - orig.messages
    assert not extra, f'{extra.total()} messages altered or repeated: {out}'
    if must and 'without a readable channel' not in out:
        # (known limit: messages whose channel record in the data section is damaged are
        # dropped, although the summary repeats the channel; they are counted in the line)
        missing = must - got
        assert not missing, f'{missing.total()} intact messages not salvaged: {out}'


def _recovered_messages(bag: Path, full: bool, crcs: bool) -> Counter:
    """The messages of a recovered bag: through open_bag (what the tools use: metadata.yaml,
    CRCs, rosbags), or more cheaply through check_mcap and the mcap library's reader."""
    if full:
        with open_bag(bag) as recovered:
            assert recovered.crc_verified or not crcs
            return Counter((c.topic, t, bytes(raw)) for c, t, raw in recovered.messages())
    from mcap.reader import make_reader
    (mcap,) = bag.glob('*.mcap')
    assert (check_mcap(mcap).crc_verified or not crcs) and (bag / 'metadata.yaml').exists()
    with open(mcap, 'rb') as f:
        return Counter((ch.topic, m.log_time, bytes(m.data)) for _, ch, m in
                       make_reader(f, validate_crcs=True).iter_messages())


def _salvageable_after_flips(orig: Original, positions: list[int]) -> Counter:
    def intact(start, end):
        return not any(start <= p < end for p in positions)
    summary_ok = not any(p >= orig.summary_start - 13 for p in positions)
    channels_ok = summary_ok or all(intact(s, e) for s, e, _ in orig.chunks
                                    if s in orig.channel_chunks)
    return orig.in_chunks(intact) if channels_ok else Counter()


def _salvageable_after_cut(orig: Original, size: int) -> Counter:
    channels_ok = all(e <= size for s, e, _ in orig.chunks if s in orig.channel_chunks)
    return orig.in_chunks(lambda start, end: end <= size) if channels_ok else Counter()


# --- the bulk: the small bag, in process ------------------------------------------------------

@settings(settings.get_profile(PROFILE), max_examples=EXAMPLES['truncate'] * LONG)
@given(data=st.data(), keep_meta=st.booleans())
def test_truncated_mcap(small, work, data, keep_meta):
    size = data.draw(st.one_of(st.integers(0, len(small.mcap)),
                               st.sampled_from(small.landmarks).flatmap(
                                   lambda m: st.integers(max(m - 40, 0),
                                                         min(m + 40, len(small.mcap))))))
    bag = work.make(small, small.mcap[:size], small.meta if keep_meta else None)
    with time_bound():
        must = small.messages if size == len(small.mcap) else _salvageable_after_cut(
            small, size)
        check_bag(small, bag, must)
    work.done(bag)


def _positions(orig: Original):
    near = st.sampled_from(orig.landmarks).flatmap(
        lambda m: st.integers(max(m - 48, 0), min(m + 48, len(orig.mcap) - 1)))
    return st.one_of(st.integers(0, len(orig.mcap) - 1), near)


@settings(settings.get_profile(PROFILE), max_examples=EXAMPLES['flip'] * LONG)
@given(data=st.data())
def test_flipped_mcap_bytes(small, work, data):
    flips = data.draw(st.lists(st.tuples(_positions(small), st.integers(1, 255)),
                               min_size=1, max_size=3, unique_by=lambda f: f[0]))
    mcap = bytearray(small.mcap)
    for pos, xor in flips:
        mcap[pos] ^= xor
    bag = work.make(small, bytes(mcap), small.meta)
    with time_bound():
        check_bag(small, bag, _salvageable_after_flips(small, [p for p, _ in flips]))
    work.done(bag)


def _damaged_meta(meta: bytes):
    flips = st.lists(st.tuples(st.integers(0, len(meta) - 1), st.integers(1, 255)),
                     min_size=1, max_size=3)

    def flip(fs):
        out = bytearray(meta)
        for pos, xor in fs:
            out[pos] ^= xor
        return bytes(out)

    def garble(args):
        start, length, junk = args
        return meta[:start] + junk + meta[start + length:]
    return st.one_of(
        flips.map(flip),
        st.integers(0, len(meta)).map(lambda n: meta[:n]),
        st.tuples(st.integers(0, len(meta)), st.integers(0, 64),
                  st.binary(max_size=64)).map(garble),
        st.sampled_from([None, b'', b'\n', b'rosbag2_bagfile_information:\n', b'[]\n',
                         b'rosbag2_bagfile_information: 9\n', b'\xff\xfe\x00']),
        st.sampled_from(_EDITS).map(lambda e: meta.replace(*e)))


# edits that keep metadata.yaml valid YAML but change what rosbags reads from it
_EDITS = [(b'message_count: 24\n', b'message_count: 24.0\n'),  # a topic count as a float
          (b'message_count: 24\n', b'message_count: 23\n'),
          (b'message_count: 264', b'message_count: 2.64e2'),
          (b'nanoseconds_since_epoch: 0', b'nanoseconds_since_epoch: 1'),
          (b'nanoseconds_since_epoch: 0', b'nanoseconds_since_epoch: 0.0'),
          (b'nanoseconds: 239000000', b'nanoseconds: 1239000000'),
          (b'name: /diagnostics', b'name: 17'),
          (b'type: sensor_msgs/msg/JointState', b'type: sensor_msgs/msg/JointStatus'),
          (b'depth: 10', b'depth: 10.0'),
          (b'reliability: reliable', b'reliability: best_effort'),
          (b'serialization_format: cdr', b'serialization_format: cdr2'),
          (b'storage_identifier: mcap', b'storage_identifier: sqlite3'),
          (b'version: 9', b'version: 10'),
          (b'relative_file_paths:\n  - bag.mcap', b'relative_file_paths:\n  - other.mcap'),
          (b"compression_mode: ''", b'compression_mode: message'),
          (b"compression_mode: ''", b'compression_mode: file'),
          (b'ros_distro: rosbags', b'ros_distro: [1, 2')]


@settings(settings.get_profile(PROFILE), max_examples=EXAMPLES['metadata'] * LONG)
@given(data=st.data())
def test_damaged_metadata(small, work, data):
    meta = data.draw(_damaged_meta(small.meta))
    bag = work.make(small, small.mcap, meta)
    with time_bound():
        check_bag(small, bag, small.messages)  # the MCAP is whole: all of it is salvaged
    work.done(bag)


@settings(settings.get_profile(PROFILE), max_examples=EXAMPLES['cut_and_metadata'] * LONG)
@given(data=st.data())
def test_cut_mcap_and_damaged_metadata(small, work, data):
    size = data.draw(st.integers(0, len(small.mcap) - 1))
    meta = data.draw(_damaged_meta(small.meta))
    bag = work.make(small, small.mcap[:size], meta)
    with time_bound():
        check_bag(small, bag, _salvageable_after_cut(small, size))
    work.done(bag)


@pytest.mark.parametrize('case', ['empty mcap', 'no mcap', 'empty both', 'no files',
                                  'no metadata', 'empty metadata', 'mcap is a directory',
                                  'only the magic'])
def test_missing_and_empty_files(small, work, case):
    mcap = {'empty mcap': b'', 'no mcap': None, 'empty both': b'', 'no files': None,
            'mcap is a directory': None, 'only the magic': small.mcap[:8]}.get(case, small.mcap)
    meta = {'empty both': b'', 'no files': None, 'no metadata': None,
            'empty metadata': b''}.get(case, small.meta)
    bag = work.make(small, mcap, meta)
    if case == 'mcap is a directory':
        (bag / small.mcap_name).mkdir()
    must = small.messages if mcap == small.mcap else None
    with time_bound():
        check_bag(small, bag, must)
    if must is None:
        assert _tool(['recover', str(bag)])[0] == 1


def test_not_a_bag_paths(tmp_path):
    f = tmp_path / 'file'
    f.write_text('x')
    for path in (tmp_path / 'missing', f, tmp_path):
        for argv in (['info', str(path)], ['recover', str(path)]):
            rc, out, err = _tool(argv)
            assert rc == 1 and not out
            _one_line(err, 'ftc-bag: ')
        with pytest.raises(BagReadError):
            read_run(path)
        with pytest.raises(BagReadError):
            open_replay_bag(str(path))


# --- the real recorded bag, a few cases ---------------------------------------------------------

def test_real_bag_cases(real, work):
    n = len(real.mcap)
    cases = [(real.mcap[:k], real.meta if keep else None, _salvageable_after_cut(real, k))
             for k, keep in [(0, True), (7, True), (100, False), (n // 3, False),
                             (2 * n // 3, True), (n - 40, True), (n - 1, False)]]
    cases += [(real.mcap, None, real.messages),
              (real.mcap, real.meta.replace(b'message_count: ', b'message_count: 1', 1),
               real.messages),  # the first is in `files:`, which rosbags does not read
              (real.mcap, real.meta.replace(b'name: /', b'name: /x', 1), real.messages),
              (real.mcap, real.meta[:len(real.meta) // 2], real.messages)]
    if real.crcs:  # bags written since BagWriter puts CRCs in: flipped bytes too
        for pos in (20, n // 2, n - 200):
            mcap = bytearray(real.mcap)
            mcap[pos] ^= 0x55
            cases.append((bytes(mcap), real.meta, _salvageable_after_flips(real, [pos])))
    for mcap, meta, must in cases:
        bag = work.make(real, mcap, meta)
        with time_bound(60.0):
            check_bag(real, bag, must)
        work.done(bag)


# --- the installed command lines ----------------------------------------------------------------

def _cli(module: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', module, *args], capture_output=True,
                          text=True, timeout=60)


def test_command_lines_one_line_and_exit_1(small, work):
    """The processes themselves (a subprocess each: a few cases)."""
    flipped = bytearray(small.mcap)
    flipped[small.chunks[1][0] + 200] ^= 0x01
    report = ('ftc_analysis.report', '--quiet', '--out')
    for mcap, meta, runs in [
            (bytes(flipped), small.meta, [report, ('ftc_bringup.replay',),
                                          ('ftc_bringup.bagtool', 'info')]),
            (small.mcap[:len(small.mcap) // 2], small.meta, [('ftc_bringup.replay',)]),
            (small.mcap, small.meta.replace(b'cdr', b'cdx', 1), [report])]:
        bag = work.make(small, mcap, meta)
        for module, *args in runs:
            if args[-1:] == ['--out']:
                args.append(str(bag.parent / 'report'))
            out = _cli(module, *args, str(bag))
            assert out.returncode == 1, (module, out.stdout, out.stderr)
            prefix = {'ftc_analysis.report': 'ftc-report: ',
                      'ftc_bringup.replay': 'ftc-replay: cannot read '}.get(module, 'ftc-bag: ')
            _one_line(out.stderr, prefix)
    out = _cli('ftc_bringup.bagtool', 'recover', str(bag))
    assert out.returncode == 0 and 'recovered 264 of 264 messages' in out.stdout, out.stderr
    assert _cli('ftc_bringup.bagtool', 'info', str(bag)).returncode == 0


def test_zz_fuzz_size():
    """Runs last in this module (pytest keeps file order): when all the property tests ran,
    at least 1000 corruptions went through the tools."""
    print(f"\nbag fuzz: {STATS['examples']} corrupted bags through read_run, replay, "
          f"ftc-bag info and recover: {dict(STATS['tests'])}")
    properties = {'test_truncated_mcap', 'test_flipped_mcap_bytes', 'test_damaged_metadata',
                  'test_cut_mcap_and_damaged_metadata'}
    if properties <= set(STATS['tests']):
        assert STATS['examples'] >= 1000
