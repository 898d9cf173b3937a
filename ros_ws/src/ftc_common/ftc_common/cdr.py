"""Reading the few fields the nodes need straight from CDR-serialized messages (what a raw
subscription hands over), without building rclpy messages: a flood of bad messages is then
rejected at the cost of a few struct reads each, and the relay reads the stamp it delays by.

Plain CDR as ROS 2 writes it: 4 bytes of encapsulation header (0x00 0x01: little endian,
0x00 0x00: big), then the body, each primitive aligned to its own size counted from the body's
start; a string is a uint32 length (its NUL included) and its bytes; a sequence a uint32 count
and its elements, the elements' alignment applied only when there is one. Bytes after the
message are ignored, as rclpy's deserializer does (Fast DDS sizes a payload by its worst case).
ROS-free: bytes in, ints, floats and strings out; CdrError (a ValueError) says what is
wrong.
"""
from __future__ import annotations

import struct
from typing import NamedTuple


class CdrError(ValueError):
    """The bytes are not the message they were read as (cut short, or damaged)."""


class JointStateFields(NamedTuple):
    stamp_ns: int             # header.stamp [ns]
    name: list[str]
    position: tuple           # [rad]
    velocity: tuple           # [rad/s]
    effort: tuple             # [N m]


_HEAD = {1: struct.Struct('<iI'), 0: struct.Struct('>iI')}
_U32 = {1: struct.Struct('<I'), 0: struct.Struct('>I')}
_F64 = {(o, k): struct.Struct(('<' if o else '>') + f'{k}d') for o in (0, 1) for k in range(9)}


class _Reader:
    __slots__ = ('body', 'end', 'order', 'at')

    def __init__(self, data: bytes) -> None:
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise CdrError('no plain CDR encapsulation header')
        self.order = data[1]
        self.body = memoryview(data)[4:]
        self.end = len(self.body)
        self.at = 0

    def u32(self) -> int:
        at = (self.at + 3) & ~3
        if at + 4 > self.end:
            raise CdrError('cut short')
        self.at = at + 4
        return _U32[self.order].unpack_from(self.body, at)[0]

    def string(self) -> str:
        """A string; as rclpy reads them, an undecodable byte is replaced (U+FFFD) and a
        length of 0 is the empty string."""
        n = self.u32()
        at = self.at
        if n == 0:
            return ''
        if not n <= self.end - at or self.body[at + n - 1] != 0:
            raise CdrError('a string longer than the message, or not NUL-terminated')
        self.at = at + n
        return str(self.body[at:at + n - 1], 'utf-8', 'replace')

    def count(self, least_size: int) -> int:
        k = self.u32()
        if k * least_size > self.end - self.at:
            raise CdrError('a sequence longer than the message')
        return k

    def float64s(self) -> tuple:
        k = self.count(8)
        if not k:
            return ()
        at = (self.at + 7) & ~7
        if at + 8 * k > self.end:
            raise CdrError('cut short')
        unpack = _F64.get((self.order, k)) or struct.Struct(
            ('<' if self.order else '>') + f'{k}d')
        self.at = at + 8 * k
        return unpack.unpack_from(self.body, at)

    def header(self) -> tuple[int, int]:
        """(sec, nanosec) of the std_msgs/Header stamp that opens the message."""
        if self.end < 8:
            raise CdrError('too short to hold a header stamp')
        self.at = 8
        return _HEAD[self.order].unpack_from(self.body, 0)

    def stamp_ns(self) -> int:
        sec, nanosec = self.header()
        if nanosec >= 1_000_000_000:
            raise CdrError(f'stamp nanosec {nanosec} out of range')
        return sec * 1_000_000_000 + nanosec


def header_stamp(data: bytes) -> tuple[int, int]:
    """(sec, nanosec) of the std_msgs/Header stamp that opens a message."""
    return _Reader(data).header()


def joint_state(data: bytes) -> JointStateFields:
    """The fields of a sensor_msgs/JointState (header.frame_id is read past)."""
    r = _Reader(data)
    stamp = r.stamp_ns()
    r.string()  # header.frame_id
    names = [r.string() for _ in range(r.count(5))]
    return JointStateFields(stamp, names, r.float64s(), r.float64s(), r.float64s())


def float64_multiarray(data: bytes) -> tuple:
    """The data of a std_msgs/Float64MultiArray (its layout is read past)."""
    r = _Reader(data)
    for _ in range(r.count(12)):  # layout.dim: label, size, stride
        r.string()
        r.u32()
        r.u32()
    r.u32()  # layout.data_offset
    return r.float64s()
