"""The graph's QoS profiles, in one place.

STATE_QOS is for the control path (plant -> relay -> controller -> plant): reliable, a bounded
history, because a sample that waited behind 200 newer ones is of no use to a controller.

LOSSLESS_QOS is for the analysis paths, where every sample counts (the observer integrates
each one; the recorder and test probes must see them all): reliable with KEEP_ALL history, so
a reader that falls behind applies back-pressure to the writer (its samples stay unacknowledged
until taken) instead of losing the oldest.
"""
from __future__ import annotations

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

STATE_DEPTH = 200

STATE_QOS = QoSProfile(depth=STATE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
LOSSLESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                          reliability=ReliabilityPolicy.RELIABLE)
