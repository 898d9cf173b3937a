"""Throttled log lines that cost next to nothing when they are held back.

rclpy's `throttle_duration_sec` decides to suppress a line only after inspecting the caller's
frame: about 0.2 ms per call on this machine, so a 1 kHz flood of dropped messages spent a fifth
of a core on log lines nobody saw, and delayed the valid samples queued behind them. This reads
a monotonic clock first, and says on the next line it lets through how many it held back.
"""
from __future__ import annotations

import time
from typing import Callable


class Throttled:
    """`log(message)` at most once per `period` [s]; `log` is a bound logger method such as
    `node.get_logger().warn`."""

    def __init__(self, log: Callable[[str], object], period: float = 1.0) -> None:
        self._log = log
        self._period = period
        self._next = -float('inf')
        self.held_back = 0  # since the last line let through

    def __call__(self, message: str) -> None:
        now = time.monotonic()
        if now < self._next:
            self.held_back += 1
            return
        if self.held_back:
            message = f'{message} (+{self.held_back} like it in the last {self._period:g} s)'
            self.held_back = 0
        self._next = now + self._period
        self._log(message)
