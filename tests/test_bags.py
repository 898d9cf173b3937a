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
        node.create_subscription(JointState, TOPIC, lambda m: got.append(
            (time.monotonic(), m.position[0])), QOS)
        node.create_subscription(ClockMsg, '/clock', lambda m: clock.append(
            m.clock.sec + m.clock.nanosec * 1e-9), 100)
        ex.add_node(node)
        proc = subprocess.Popen([replay, str(bag), '--start-offset', '1.0', '--rate', '2',
                                 '--clock', '50', '--wait-for-subscribers', '1'],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        assert spin_until(ex, lambda: proc.poll() is not None and len(got) >= 100, 30.0)
        out = proc.stdout.read()
        assert proc.returncode == 0, out
        # the second half of the bag, in order, over about (1 s of bag time) / 2
        assert [v for _, v in got] == [float(k) for k in range(100, 200)]
        assert 0.4 < got[-1][0] - got[0][0] < 0.8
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
