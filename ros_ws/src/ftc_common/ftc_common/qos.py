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
LIVELINESS_LEASE seconds (DDS asserts it for the process, at no cost to the node), and the
readers that must notice a dead peer (the plant of its commands, the controller of its samples
and estimate) request it with LIVE_STATE_QOS: a writer's death is then reported to them by
the middleware within the lease (ftc_common.liveliness). In Fast DDS the reader's requested
lease is what it checks, so it is the bound. A writer must offer a lease no longer than a
reader requests to match it: writers to those topics from outside the graph need
LIVE_WRITER_QOS (the default QoS, an infinite lease, is refused with an incompatible-QoS
warning naming LIVELINESS).
"""
from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

STATE_DEPTH = 200
OUTPUT_DEPTH = 5000
LIVELINESS_LEASE = 0.75  # [s]: a dead writer is visible to its readers within this

_LEASE = {'liveliness': LivelinessPolicy.AUTOMATIC,
          'liveliness_lease_duration': Duration(seconds=LIVELINESS_LEASE)}
STATE_QOS = QoSProfile(depth=STATE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
LIVE_STATE_QOS = QoSProfile(depth=STATE_DEPTH, reliability=ReliabilityPolicy.RELIABLE, **_LEASE)
COMMAND_DEPTH = 2000
LIVE_COMMAND_QOS = QoSProfile(depth=COMMAND_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                              **_LEASE)
OUTPUT_QOS = QoSProfile(depth=OUTPUT_DEPTH, reliability=ReliabilityPolicy.RELIABLE, **_LEASE)
LIVE_WRITER_QOS = OUTPUT_QOS
LOSSLESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                          reliability=ReliabilityPolicy.RELIABLE)
