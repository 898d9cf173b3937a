"""Conversions between builtin_interfaces/Time and int nanoseconds or float seconds."""
from __future__ import annotations

from builtin_interfaces.msg import Time


def stamp_to_ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def ns_to_stamp(ns: int) -> Time:
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def seconds_to_ns(t: float) -> int:
    """Round seconds to the nearest nanosecond (so k * h stamps do not drift)."""
    return int(round(t * 1e9))
