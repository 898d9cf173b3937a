"""The recorder as a process: every published message in the bag, a bag other tools open, clean
close on SIGINT and SIGTERM, and recovery after SIGKILL."""
from __future__ import annotations

import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from ftc_analysis.bagdata import BagReadError, read_run
from ftc_common.stamps import ns_to_stamp
from ftc_common.testing import NodeProcess, node_executable, ros_context, spin_until

TOPIC = '/test_bags/joint_states'
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def _publish(ex, node, pub, n: int, rate: float) -> None:
    """n JointStates with stamps k ms, position [k, -k], at about `rate` Hz."""
    period = 1.0 / rate
    t_next = time.monotonic()
    for k in range(n):
        msg = JointState(name=['joint1', 'joint2'], position=[float(k), -float(k)])
        msg.header.stamp = ns_to_stamp(k * 1_000_000)
        pub.publish(msg)
        t_next += period
        while time.monotonic() < t_next:
            ex.spin_once(timeout_sec=max(t_next - time.monotonic(), 0.0))


def _record(bag: Path, n: int, stop) -> NodeProcess:
    """A recorder process on TOPIC, n messages published to it at 1 kHz, then `stop(ex, rec)`."""
    with ros_context() as (ctx, ex), NodeProcess('ftc_bringup', 'recorder_node', {
            'output': str(bag), 'topics': [TOPIC], 'discovery_period': 0.05}) as rec:
        node = Node('talker', context=ctx)
        ex.add_node(node)
        pub = node.create_publisher(JointState, TOPIC, QOS)
        assert spin_until(ex, lambda: pub.get_subscription_count() >= 1, 20.0), rec.output()
        _publish(ex, node, pub, n, 1000.0)
        stop(ex, rec)
    return rec


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_every_message_in_the_bag_and_a_clean_close(tmp_path, sig):
    bag = tmp_path / 'bag'
    n = 3000

    def stop(ex, rec):
        rec.proc.send_signal(sig)
        assert rec.proc.wait(20) == 0, rec.output()
    rec = _record(bag, n, stop)
    assert 'closed: 3000 messages' in rec.output()
    meta = (bag / 'metadata.yaml').read_text()
    assert 'version: 9' in meta and 'storage_identifier: mcap' in meta
    assert 'offered_qos_profiles' in meta and 'reliability: reliable' in meta
    run = read_run(bag)
    s = run.get(TOPIC)
    assert run.counts[TOPIC] == n
    # the header stamps stay in the messages; order and content are those published
    assert np.array_equal(np.round(s.stamp * 1e3), np.arange(n))
    assert np.array_equal(s.position[:, 0], np.arange(n))
    assert np.all(np.diff(s.log) >= 0)
    # the raw MCAP as other tools see it
    from mcap.reader import make_reader
    with open(bag / 'bag.mcap', 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert reader.get_header().profile == 'ros2'
        schema = next(iter(summary.schemas.values()))
        channel = next(iter(summary.channels.values()))
        assert schema.name == 'sensor_msgs/msg/JointState' and schema.encoding == 'ros2msg'
        assert channel.message_encoding == 'cdr'
        assert 'offered_qos_profiles' in channel.metadata
        assert summary.statistics.message_count == n


def test_sigkilled_recorder_is_recovered(tmp_path):
    bag = tmp_path / 'bag'
    n = 3000

    def kill(ex, rec):
        spin_until(ex, lambda: False, 1.5)  # at least one flush after the last message
        rec.proc.kill()
        rec.proc.wait(10)
    _record(bag, n, kill)
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(BagReadError, match='ftc-bag recover'):
        read_run(bag)
    out = subprocess.run([node_executable('ftc_bringup', 'ftc-bag'), 'recover', str(bag)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert f'recovered {n} messages' in out.stdout, out.stdout
    run = read_run(bag)
    s = run.get(TOPIC)
    assert run.counts[TOPIC] == n
    assert np.array_equal(s.position[:, 0], np.arange(n))
    assert (bag / 'bag.mcap.damaged').exists()
    # a second recover finds the bag complete
    again = subprocess.run([node_executable('ftc_bringup', 'ftc-bag'), 'recover', str(bag)],
                           capture_output=True, text=True, timeout=60)
    assert again.returncode == 0 and 'complete already' in again.stdout


def test_recover_keeps_what_reached_the_disk_before_a_cut(tmp_path):
    """A file cut mid-record (a kill during a write): everything before the cut survives."""
    bag = tmp_path / 'bag'
    from ftc_bringup.bag import BagWriter, make_qos, recover
    w = BagWriter(bag)
    w.add_topic(TOPIC, 'sensor_msgs/msg/JointState', [make_qos(reliable=True,
                                                               transient_local=False,
                                                               depth=10)])
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    for k in range(2000):
        msg = store.types['sensor_msgs/msg/JointState'](
            header=store.types['std_msgs/msg/Header'](
                stamp=store.types['builtin_interfaces/msg/Time'](sec=0, nanosec=k * 1000),
                frame_id=''), name=['a'], position=np.array([float(k)]),
            velocity=np.array([]), effort=np.array([]))
        w.write(TOPIC, k * 1000, bytes(store.serialize_cdr(msg, 'sensor_msgs/msg/JointState')))
        if k == 999:
            w.flush()
    w.flush()
    mcap = bag / 'bag.mcap'
    data = mcap.read_bytes()
    # no summary (the writer never closed), and the second chunk cut in the middle
    mcap.write_bytes(data[: int(len(data) * 0.75)])
    r = recover(bag)
    assert r.truncated and r.messages == 1000
    s = read_run(bag).get(TOPIC)
    assert np.array_equal(s.position[:, 0], np.arange(1000))


def test_corrupt_bag_is_one_line(tmp_path):
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information:\n  version: 9\n')
    (bag / 'bag.mcap').write_bytes(b'\x89MCAP0\r\n' + b'\x00' * 50)
    out = subprocess.run([shutil.which('ftc-report'), str(bag)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 1
    assert out.stderr.count('\n') == 1 and out.stderr.startswith('ftc-report: '), out.stderr
    assert 'Traceback' not in out.stderr


def _synthetic_bag(bag: Path, n: int = 200, period_ns: int = 10_000_000) -> None:
    """n JointStates on TOPIC with log times k * period from 0 and stamps equal to them."""
    from rosbags.typesys import Stores, get_typestore

    from ftc_bringup.bag import BagWriter, make_qos
    store = get_typestore(Stores.ROS2_JAZZY)
    T = store.types
    w = BagWriter(bag)
    w.add_topic(TOPIC, 'sensor_msgs/msg/JointState',
                [make_qos(reliable=True, transient_local=False, depth=10)])
    for k in range(n):
        msg = T['sensor_msgs/msg/JointState'](
            header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
                sec=(k * period_ns) // 10**9, nanosec=(k * period_ns) % 10**9), frame_id=''),
            name=['joint1'], position=np.array([float(k)]), velocity=np.array([]),
            effort=np.array([]))
        w.write(TOPIC, k * period_ns,
                bytes(store.serialize_cdr(msg, 'sensor_msgs/msg/JointState')))
    w.close()


def test_replay_offset_rate_clock_and_loop(tmp_path):
    from rosgraph_msgs.msg import Clock as ClockMsg
    bag = tmp_path / 'bag'
    _synthetic_bag(bag)  # 2 s of bag time
    replay = shutil.which('ftc-replay')
    with ros_context() as (ctx, ex):
        node = Node('probe', context=ctx)
        got, clock = [], []
        # (publication time [s], value): the writer's source timestamp, not when this probe
        # read it (a loaded probe once read 100 messages in 0.18 s)
        node.create_subscription(JointState, TOPIC, lambda m, info: got.append(
            (info['source_timestamp'] * 1e-9, m.position[0])), QOS)
        node.create_subscription(ClockMsg, '/clock', lambda m: clock.append(
            m.clock.sec + m.clock.nanosec * 1e-9), 100)
        ex.add_node(node)
        proc = subprocess.Popen([replay, str(bag), '--start-offset', '1.0', '--rate', '2',
                                 '--clock', '50', '--wait-for-subscribers', '1'],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        assert spin_until(ex, lambda: proc.poll() is not None and len(got) >= 100, 30.0)
        out = proc.stdout.read()
        assert proc.returncode == 0, out
        # the second half of the bag, in order, published over about (1 s of bag time) / 2
        # (99 intervals of 5 ms; at rate 1 it would be 0.99 s)
        assert [v for _, v in got] == [float(k) for k in range(100, 200)]
        assert 0.4 < got[-1][0] - got[0][0] < 0.8, got[-1][0] - got[0][0]
        # /clock follows the bag time of what was published
        assert clock and all(0.99 <= c <= 1.991 for c in clock)
        assert all(b >= a for a, b in zip(clock, clock[1:]))

        got.clear()
        loop = subprocess.Popen([replay, str(bag), '--rate', '4', '--loop',
                                 '--wait-for-subscribers', '1'],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        assert spin_until(ex, lambda: len(got) >= 450, 30.0), len(got)
        loop.send_signal(signal.SIGINT)
        loop.wait(10)
    values = [v for _, v in got[:450]]
    assert values[:200] == [float(k) for k in range(200)]
    assert values[200:400] == [float(k) for k in range(200)]  # from the start again


def test_replay_of_a_missing_bag_is_one_line(tmp_path):
    out = subprocess.run([shutil.which('ftc-replay'), str(tmp_path / 'nope')],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 1 and out.stderr.startswith('ftc-replay: cannot read')
    assert out.stderr.count('\n') == 1


def _bagtool(*argv: str) -> tuple[int, str, str]:
    """ftc-bag in process (its main), as (status, stdout, stderr)."""
    import contextlib
    import io

    from ftc_bringup import bagtool
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = bagtool.main(list(argv))
    return rc, out.getvalue(), err.getvalue()


def test_bag_info_gives_what_ros2_bag_info_gives(tmp_path):
    bag = tmp_path / 'bag'
    _synthetic_bag(bag)  # 200 messages, log times 0 .. 1.99 s
    out = subprocess.run([node_executable('ftc_bringup', 'ftc-bag'), 'info', str(bag)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    fields = {k.strip(): v.strip() for k, _, v in (ln.partition(':') for ln in lines
                                                   if not ln.startswith('  '))}
    assert fields['Files'] == 'bag.mcap'
    assert fields['Bag size'].endswith('KiB')
    assert fields['Storage id'].startswith('mcap (rosbag2 version 9')
    assert fields['Integrity'].startswith('CRCs verified')
    assert fields['Duration'] == '1.990000000 s'
    assert fields['Start'].endswith('(0.000000000)') and fields['End'].endswith('(1.990000000)')
    assert fields['Messages'] == '200' and fields['Topics'] == '1'
    topic = [ln.split() for ln in lines if ln.startswith('  ')]
    assert topic == [[TOPIC, 'sensor_msgs/msg/JointState', '200', 'cdr,', 'reliable,',
                      'volatile']]


def test_bag_writer_puts_crcs_that_the_mcap_library_checks(tmp_path):
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader
    bag = tmp_path / 'bag'
    _synthetic_bag(bag)
    with open(bag / 'bag.mcap', 'rb') as f:
        records = list(StreamReader(f, validate_crcs=True).records)  # chunk and data CRCs
        f.seek(0)
        assert len(list(make_reader(f, validate_crcs=True).iter_messages())) == 200
    from mcap.records import Chunk, DataEnd, Footer
    assert all(r.uncompressed_crc for r in records if isinstance(r, Chunk))
    assert [r.data_section_crc != 0 for r in records if isinstance(r, DataEnd)] == [True]
    assert [r.summary_crc != 0 for r in records if isinstance(r, Footer)] == [True]


def test_corrupt_payload_is_detected_not_read(tmp_path):
    from ftc_bringup.replay import open_replay_bag
    bag = tmp_path / 'bag'
    _synthetic_bag(bag)
    mcap = bag / 'bag.mcap'
    data = bytearray(mcap.read_bytes())
    data[len(data) // 3] ^= 0x04  # inside a message of the chunk
    mcap.write_bytes(bytes(data))
    with pytest.raises(BagReadError, match='data CRC mismatch'):
        read_run(bag)
    with pytest.raises(BagReadError, match='data CRC mismatch'):
        open_replay_bag(str(bag))
    rc, out, err = _bagtool('info', str(bag))
    assert rc == 1 and not out and err.count('\n') == 1 and 'data CRC mismatch' in err


def _chunked_bag(bag: Path, n: int = 400, every: int = 50, close: bool = True) -> bytes:
    """n JointStates (position k) in chunks of `every`; without `close`, the file as a killed
    writer leaves it (no summary, no footer)."""
    from rosbags.typesys import Stores, get_typestore

    from ftc_bringup.bag import BagWriter, make_qos
    store = get_typestore(Stores.ROS2_JAZZY)
    T = store.types
    w = BagWriter(bag)
    w.add_topic(TOPIC, 'sensor_msgs/msg/JointState',
                [make_qos(reliable=True, transient_local=False, depth=10)])
    for k in range(n):
        msg = T['sensor_msgs/msg/JointState'](
            header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
                sec=0, nanosec=k), frame_id=''), name=['j'], position=np.array([float(k)]),
            velocity=np.array([]), effort=np.array([]))
        w.write(TOPIC, k * 1000, bytes(store.serialize_cdr(msg, 'sensor_msgs/msg/JointState')))
        if k % every == every - 1:
            w.flush()
    if close:
        w.close()
    return (bag / 'bag.mcap').read_bytes()


def test_recover_reads_through_the_index_past_a_damaged_start(tmp_path):
    """Damaged opening records (header, the first chunk's length): the chunk index in the
    summary still leads to every chunk, and the summary has the channel."""
    bag = tmp_path / 'bag'
    data = bytearray(_chunked_bag(bag))
    for pos in (10, 12, 8 + 9 + 26 + 3):  # the header's length and profile, chunk 1's length
        data[pos] ^= 0x5A
    (bag / 'bag.mcap').write_bytes(bytes(data))
    rc, out, err = _bagtool('recover', str(bag))
    assert rc == 0, err
    assert 'recovered 400 of 400 messages on 1 topics' in out, out
    s = read_run(bag).get(TOPIC)
    assert np.array_equal(s.position[:, 0], np.arange(400))
    assert (bag / 'bag.mcap.damaged').exists() and (bag / 'metadata.yaml.damaged').exists()


def test_recover_of_a_killed_writer_skips_a_damaged_chunk_and_goes_on(tmp_path):
    """No summary (the writer was killed) and a flipped byte in the second chunk: the stream
    of records resynchronises on the third chunk; only the damaged chunk is lost."""
    bag = tmp_path / 'bag'
    data = bytearray(_chunked_bag(bag, close=False))
    chunks, pos = [], 8  # the chunk records' offsets, walking the records (no summary)
    while pos + 9 <= len(data):
        opcode, length = data[pos], int.from_bytes(data[pos + 1:pos + 9], 'little')
        if opcode == 0x06:
            chunks.append(pos)
        pos += 9 + length
    assert len(chunks) == 8
    data[chunks[1] + 9 + 8] ^= 0xFF     # chunk 2's end time: not covered by its CRC
    data[chunks[1] + 200] ^= 0x01       # and its data: its CRC fails
    (bag / 'bag.mcap').write_bytes(bytes(data))
    rc, out, err = _bagtool('recover', str(bag))
    assert rc == 0, err
    assert 'recovered 350 messages on 1 topics' in out and '1 damaged chunks skipped' in out
    s = read_run(bag).get(TOPIC)
    assert np.array_equal(s.position[:, 0], np.r_[0:50, 100:400])


def test_damaged_metadata_is_rebuilt_by_recover(tmp_path):
    bag = tmp_path / 'bag'
    _synthetic_bag(bag)
    meta = bag / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('message_count: 200', 'message_count: 199'))
    with pytest.raises(BagReadError, match='metadata.yaml does not match the MCAP index'):
        read_run(bag)
    rc, out, _ = _bagtool('recover', str(bag))
    assert rc == 0 and 'recovered 200 of 200 messages' in out
    assert read_run(bag).counts == {TOPIC: 200}
    assert _bagtool('recover', str(bag))[1].endswith('complete already (200 messages); '
                                                     'nothing to do\n')
