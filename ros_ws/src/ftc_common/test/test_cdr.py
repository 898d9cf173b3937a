"""The CDR readers (ftc_common.cdr) against rclpy's own serialization: the same fields and the
same verdict for every message rclpy writes, and a reason (never another exception) for bytes
that are not one."""
from __future__ import annotations

import math
import struct

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from ftc_common import cdr
from ftc_common.joint_state import parse_joint_state, parse_joint_state_cdr

NAMES = ['joint1', 'joint2']

floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                   st.floats(-10.0, 10.0))
values = st.lists(floats, max_size=4)
# a C string ends at its first NUL: rclpy writes none past it; and UTF-8 has no surrogates
text = st.text(st.characters(blacklist_categories=('Cs',), blacklist_characters='\x00'),
               max_size=8)
names = st.one_of(st.just(NAMES), st.just(NAMES[::-1]), st.just([]),
                  st.lists(st.sampled_from(['joint1', 'joint2', 'a', 'é', '']), max_size=3))


def _message(sec, nanosec, frame, name, position, velocity, effort) -> JointState:
    m = JointState(name=name, position=position, velocity=velocity, effort=effort)
    m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = sec, nanosec, frame
    return m


def _same(a, b) -> bool:
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    return math.isclose(a[0], b[0] * 1e-9, rel_tol=0, abs_tol=0) and \
        np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])


@settings(max_examples=400, deadline=None)
@given(st.integers(-2**31, 2**31 - 1), st.integers(0, 999_999_999),
       st.sampled_from(['', 'base', 'a_longer_frame']), names, values, values, values)
def test_the_same_verdict_as_parse_joint_state(sec, nanosec, frame, name, pos, vel, eff):
    m = _message(sec, nanosec, frame, name, pos, vel, eff)
    raw = parse_joint_state_cdr(serialize_message(m), NAMES)
    assert _same(parse_joint_state(m, NAMES), raw), (m, raw)
    if not isinstance(raw, str):
        assert raw[0] == sec * 1_000_000_000 + nanosec  # the exact integer stamp


def test_a_plant_sample_reads_back_exactly():
    m = _message(1766000000, 5_000_000, '', NAMES, [0.1, -0.2], [0.3, 0.4], [1.5, -2.5])
    stamp_ns, x, u = parse_joint_state_cdr(serialize_message(m), NAMES)
    assert stamp_ns == 1766000000_005_000_000
    assert x.tolist() == [0.1, -0.2, 0.3, 0.4] and u.tolist() == [1.5, -2.5]


def test_every_cut_of_a_sample_gives_a_reason():
    data = serialize_message(_message(7, 8, 'f', NAMES, [0.1, 0.2], [0.0, 0.0], [1.0, 2.0]))
    for n in range(len(data)):
        assert isinstance(parse_joint_state_cdr(data[:n], NAMES), str), n


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200))
def test_any_bytes_give_a_reason_or_a_checked_sample(data):
    out = parse_joint_state_cdr(b'\x00\x01\x00\x00' + data, NAMES)  # past the header check
    if not isinstance(out, str):
        assert np.all(np.isfinite(out[1])) and np.all(np.isfinite(out[2]))


def test_big_endian_cdr_reads_the_same_fields():
    # what a big-endian writer would send: the same fields, the same alignment
    def be(*parts):
        return b''.join(parts)
    body = be(struct.pack('>iI', 3, 4), struct.pack('>I', 1), b'\0', b'\0' * 3,
              struct.pack('>I', 2), struct.pack('>I', 7), b'joint1\0', b'\0',
              struct.pack('>I', 7), b'joint2\0', b'\0')
    arrays = b''
    for v in ([0.1, 0.2], [0.3, 0.4], [1.0, 2.0]):
        at = len(body) + len(arrays)
        pad = b'\0' * (-at % 4)
        head = struct.pack('>I', 2)
        at += len(pad) + 4
        arrays += pad + head + b'\0' * (-at % 8) + struct.pack('>2d', *v)
    stamp_ns, x, u = parse_joint_state_cdr(b'\x00\x00\x00\x00' + body + arrays, NAMES)
    assert stamp_ns == 3_000_000_004 and x.tolist() == [0.1, 0.2, 0.3, 0.4]
    assert u.tolist() == [1.0, 2.0]


def test_a_stamp_nanosec_out_of_range_is_refused():
    data = bytearray(serialize_message(_message(1, 0, '', NAMES, [0.1, 0.2], [0, 0], [0, 0])))
    struct.pack_into('<I', data, 8, 1_000_000_000)
    assert 'nanosec' in parse_joint_state_cdr(bytes(data), NAMES)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(text, st.integers(0, 2**32 - 1),
                          st.integers(0, 2**32 - 1)), max_size=3),
       st.integers(0, 2**32 - 1), st.lists(st.floats(width=64), max_size=12))
def test_float64_multiarray_reads_what_rclpy_wrote(dims, offset, data):
    m = Float64MultiArray(data=data)
    m.layout.dim = [MultiArrayDimension(label=a, size=b, stride=c) for a, b, c in dims]
    m.layout.data_offset = offset
    raw = serialize_message(m)
    assert np.array_equal(cdr.float64_multiarray(raw), np.asarray(data, float),
                          equal_nan=True)
    for n in range(0, len(raw) - 1, 3):
        try:
            cdr.float64_multiarray(raw[:n])
        except cdr.CdrError:
            continue
        assert n >= len(raw) - 8 * len(data) - 7 and not data, n  # only trailing data cut


@settings(max_examples=200, deadline=None)
@given(st.integers(-2**31, 2**31 - 1), st.integers(0, 999_999_999), text,
       st.lists(text, max_size=3), values, values, values)
def test_joint_state_fields_are_rclpys(sec, nanosec, frame, name, pos, vel, eff):
    m = _message(sec, nanosec, frame, name, pos, vel, eff)
    f = cdr.joint_state(serialize_message(m))
    assert f.stamp_ns == sec * 1_000_000_000 + nanosec and f.name == name
    for got, want in ((f.position, pos), (f.velocity, vel), (f.effort, eff)):
        assert np.array_equal(got, np.asarray(want, float), equal_nan=True)
    assert cdr.header_stamp(serialize_message(m)) == (sec, nanosec)


def test_an_undecodable_name_reads_as_rclpy_reads_it():
    data = bytearray(serialize_message(_message(1, 0, 'frame', NAMES, [0.1, 0.2], [0, 0],
                                                [0, 0])))
    at = data.index(b'frame')
    data[at] = 0xff  # not UTF-8: rclpy replaces it
    f = cdr.joint_state(bytes(data))
    assert f.name == NAMES and f.position == (0.1, 0.2)
