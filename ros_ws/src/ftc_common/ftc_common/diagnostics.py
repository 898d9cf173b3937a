"""Building /diagnostics messages from counters."""
from __future__ import annotations

import time
from typing import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from .stamps import ns_to_stamp

# Levels as DiagnosticStatus defines them (single bytes).
OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE


def status(name: str, level: bytes, message: str, values: Mapping[str, object],
           hardware_id: str = '') -> DiagnosticStatus:
    return DiagnosticStatus(
        level=level if isinstance(level, bytes) else bytes([level]), name=name, message=message, hardware_id=hardware_id,
        values=[KeyValue(key=k, value=_fmt(v)) for k, v in values.items()])


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f'{v:.6g}'
    return str(v)


class DiagnosticsPublisher:
    """Publishes the statuses returned by `collect()` on /diagnostics every `period` seconds.

    Every status also carries the node process's CPU time (`process_cpu_s`, user + system,
    all threads) and a steady clock (`steady_s`), both in seconds: two of them give the
    process's CPU share between them (ftc_analysis.bagdata.cpu_shares).

    `stamp_ns`: the time [ns] a message is stamped with, for a node whose time is not its clock
    (a lockstep node reading no /clock: its newest sample's stamp); default the node's clock."""

    def __init__(self, node: Node, collect, period: float = 1.0, stamp_ns=None) -> None:
        self._node = node
        self._collect = collect
        self._stamp_ns = stamp_ns or (lambda: node.get_clock().now().nanoseconds)
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._timer = node.create_timer(period, self.publish)

    def publish(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = ns_to_stamp(max(int(self._stamp_ns()), 0))
        msg.status = list(self._collect())
        process = [KeyValue(key='process_cpu_s', value=f'{time.process_time():.6f}'),
                   KeyValue(key='steady_s', value=f'{time.monotonic():.6f}')]
        for st in msg.status:
            st.values.extend(process)
        self._pub.publish(msg)
