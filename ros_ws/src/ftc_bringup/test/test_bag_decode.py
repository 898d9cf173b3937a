"""What Fast DDS publishes, the analysis reads: a JointState with an empty sequence (a driver
that reports no effort) comes with bytes after its end, which rclpy's decoder ignores and
rosbags' refuses; ftc_analysis.bagdata.decode_cdr reads it as rclpy does, and read_run reads a
bag of such samples instead of refusing the whole bag."""
from __future__ import annotations

import math
import os
import struct

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from ftc_analysis.bagdata import decode_cdr, read_run
from ftc_bringup.bag import BagWriter, make_qos
from ftc_common.stamps import ns_to_stamp

JS = 'sensor_msgs/msg/JointState'
NAMES = ['joint1', 'joint2']
# (name, position, velocity, effort): every field filled, the trailing one empty, all empty
SHAPES = [(NAMES, [0.1, 0.2], [0.3, 0.4], [1.0, 2.0]),
          (NAMES, [0.1, 0.2], [0.3, 0.4], []),
          (NAMES, [], [], [1.0, 2.0]),
          ([], [], [], [])]


def _raw(shape, k: int = 0) -> bytes:
    name, position, velocity, effort = shape
    msg = JointState(name=name, position=position, velocity=velocity, effort=effort)
    msg.header.stamp = ns_to_stamp(1_000_000_000 + 5_000_000 * k)
    return bytes(serialize_message(msg))


@pytest.fixture(scope='module')
def store():
    return get_typestore(Stores.ROS2_JAZZY)


@pytest.mark.parametrize('shape', SHAPES, ids=['full', 'no effort', 'effort only', 'empty'])
def test_decoded_as_rclpy_decodes_it(store, shape):
    raw = _raw(shape)
    ours, theirs = decode_cdr(store, raw, JS), deserialize_message(raw, JointState)
    assert list(ours.name) == list(theirs.name)
    for field in ('position', 'velocity', 'effort'):
        assert np.array_equal(getattr(ours, field), np.asarray(getattr(theirs, field)))
    assert (ours.header.stamp.sec, ours.header.stamp.nanosec) == (
        theirs.header.stamp.sec, theirs.header.stamp.nanosec)


@pytest.mark.skipif(os.environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp') != 'rmw_fastrtps_cpp',
                    reason="Fast DDS's serialization is what leaves the bytes")
def test_the_payloads_rosbags_alone_refuses_are_the_empty_sequences(store):
    refused = []
    for shape in SHAPES:
        try:
            store.deserialize_cdr(_raw(shape), JS)
        except SerdeError:
            refused.append(shape)
    assert SHAPES[1] in refused and SHAPES[0] not in refused


def test_a_damaged_payload_is_still_refused(store):
    full = _raw(SHAPES[0])
    with pytest.raises(Exception):
        decode_cdr(store, full[:-12], JS)  # cut into the effort
    for junk in (4, 8, 20):  # bytes after a message with no empty sequence to account for
        with pytest.raises(SerdeError, match='size mismatch'):
            decode_cdr(store, full + bytes(junk), JS)
    # the effort's length lowered from 2 to 1 and to 0: its values are left after the end
    assert full[-16:] == struct.pack('<2d', 1.0, 2.0)  # the effort, last
    # its count just before, or before the 4 bytes that align the doubles
    count = next(i for i in (len(full) - 20, len(full) - 24)
                 if full[i:i + 4] == struct.pack('<I', 2))
    for n in (1, 0):
        damaged = full[:count] + struct.pack('<I', n) + full[count + 4:]
        with pytest.raises(SerdeError, match='size mismatch'):
            decode_cdr(store, damaged, JS)


def test_a_bag_of_samples_without_effort_reads(tmp_path):
    writer = BagWriter(tmp_path / 'bag')
    writer.add_topic('/joint_states', JS, [make_qos(reliable=True, transient_local=False,
                                                    depth=10)])
    for k in range(20):
        writer.write('/joint_states', 1_000_000_000 + 5_000_000 * k, _raw(SHAPES[k % 2], k))
    writer.close()
    js = read_run(tmp_path / 'bag').get('/joint_states')
    assert np.allclose(js.stamp - js.stamp[0], 0.005 * np.arange(20), atol=1e-9)
    assert np.array_equal(js.position, np.tile([0.1, 0.2], (20, 1)))
    # a sample without effort has none: NaN, not a number made up
    assert np.array_equal(js.effort[0::2], np.tile([1.0, 2.0], (10, 1)))
    assert all(math.isnan(v) for v in js.effort[1::2].ravel())
