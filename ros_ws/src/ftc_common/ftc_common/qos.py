"""The graph's QoS profiles, in one place.

STATE_QOS is for the readers of the control path (relay, controller, plant): reliable, a
bounded history, because a sample that waited behind 200 newer ones is of no use to a
controller. The plant's command reader keeps COMMAND_DEPTH: a flood of bad commands at 1 kHz
beside the controller's 100 Hz fills 200 in 0.18 s, which a plant stalled by a loaded machine
exceeded (9 of 2287 valid commands lost once); each command replaces the one before, so a
deeper queue costs nothing but memory.

OUTPUT_QOS is for the writers of every sample-rate topic: reliable with a history deep enough
(OUTPUT_DEPTH, 5 s at 1 kHz) that a reader stalled by the machine still gets every sample. A
KEEP_LAST writer drops what its history overwrites even when a reliable reader has not yet
acknowledged it: with 200, a recorder stalled for half a second of a lockstep run lost 26
samples of every topic (seen under load). It costs memory only (about 1 MiB a topic).

LOSSLESS_QOS is for the analysis paths, where every sample counts (the observer integrates
each one; the recorder and test probes must see them all): reliable with KEEP_ALL history, so
a reader that falls behind applies back-pressure to the writer (its samples stay unacknowledged
until taken) instead of losing the oldest.

Liveliness: every writer of OUTPUT_QOS offers an AUTOMATIC liveliness lease of
LIVELINESS_LEASE seconds (DDS asserts it for the process, at no cost to the node). The readers
of the control path (the plant's commands, the controller's samples and estimate) request no
lease (STATE_QOS, COMMAND_QOS), so that any reliable writer of the right type is heard,
ROS's default QoS included. Beside each, a watcher (ftc_common.liveliness.PeerWatch.watch,
WATCH_QOS: best effort, depth 1, raw, requesting the lease) matches the writers that offer a
lease and reports their deaths within it: in Fast DDS a reader's liveliness events come from
the lease it requests, and a reader requesting none gets no event at all (measured). A writer
without a lease is refused by the watcher only (its process logs one incompatible-QoS warning
naming LIVELINESS, and its messages still arrive); its death is noticed by the staleness rules
of the reader (the controller's stale_timeout and estimate_timeout, the plant's
command_timeout). LIVE_WRITER_QOS is what a writer from outside the graph offers to have its
death seen within the lease.
"""
from __future__ import annotations

import time
from typing import Callable

from rclpy.duration import Duration
from rclpy.qos import HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

STATE_DEPTH = 200
OUTPUT_DEPTH = 5000
# [s] a writer and a reader seen matched, for this long, before a volatile sample must reach the
# reader: discovery matches each end on its own, so the other end may match a little later
MATCH_SETTLE = 0.5


class Settled:
    """Called, True once `matched()` has held for `settle` seconds on end (steady clock): the
    matches a graph shows, given time for their other ends."""

    def __init__(self, matched: Callable[[], bool], settle: float = MATCH_SETTLE) -> None:
        self._matched, self._settle, self._since = matched, settle, None

    def __call__(self) -> bool:
        if not self._matched():
            self._since = None
            return False
        if self._since is None:
            self._since = time.monotonic()
        return time.monotonic() - self._since >= self._settle
LIVELINESS_LEASE = 0.75  # [s]: a dead writer is visible to its readers within this

_LEASE = {'liveliness': LivelinessPolicy.AUTOMATIC,
          'liveliness_lease_duration': Duration(seconds=LIVELINESS_LEASE)}
STATE_QOS = QoSProfile(depth=STATE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
COMMAND_DEPTH = 2000
COMMAND_QOS = QoSProfile(depth=COMMAND_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
OUTPUT_QOS = QoSProfile(depth=OUTPUT_DEPTH, reliability=ReliabilityPolicy.RELIABLE, **_LEASE)
LIVE_WRITER_QOS = OUTPUT_QOS
# best effort: it matches reliable and best-effort writers alike, and acknowledges nothing
WATCH_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT, **_LEASE)
LOSSLESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                          reliability=ReliabilityPolicy.RELIABLE)
