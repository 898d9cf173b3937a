"""The graph's QoS profiles, in one place.

STATE_QOS is for the readers of the control path (relay, controller, plant): reliable, a
bounded history, because a sample that waited behind 200 newer ones is of no use to a
controller.

OUTPUT_QOS is for the writers of every sample-rate topic: reliable with a history deep enough
(OUTPUT_DEPTH, 5 s at 1 kHz) that a reader stalled by the machine still gets every sample. A
KEEP_LAST writer drops what its history overwrites even when a reliable reader has not yet
acknowledged it: with 200, a recorder stalled for half a second of a lockstep run lost 26
samples of every topic (seen under load). It costs memory only (about 1 MiB a topic).

LOSSLESS_QOS is for the analysis paths, where every sample counts (the observer integrates
each one; the recorder and test probes must see them all): reliable with KEEP_ALL history, so
a reader that falls behind applies back-pressure to the writer (its samples stay unacknowledged
until taken) instead of losing the oldest.
"""
from __future__ import annotations

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

STATE_DEPTH = 200
OUTPUT_DEPTH = 5000

STATE_QOS = QoSProfile(depth=STATE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
OUTPUT_QOS = QoSProfile(depth=OUTPUT_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
LOSSLESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                          reliability=ReliabilityPolicy.RELIABLE)
