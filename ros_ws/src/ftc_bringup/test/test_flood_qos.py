"""ftc-flood waits for the readers its writers can match: its rule against what DDS matched,
for the graph's reader profiles and both of the flooder's writer profiles."""
from __future__ import annotations

import time

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from ftc_bringup.flood import QOS_CHOICES, _compatible_readers
from ftc_common.lockstep import JOIN_QOS
from ftc_common.qos import LOSSLESS_QOS, STATE_QOS, WATCH_QOS
from ftc_common.testing import ros_context

READERS = {'state': STATE_QOS, 'watch': WATCH_QOS, 'join': JOIN_QOS, 'lossless': LOSSLESS_QOS}
WRITERS = {**QOS_CHOICES,
           'best_effort': QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)}


def test_the_flooders_rule_is_what_dds_matches():
    with ros_context() as (ctx, ex):
        readers = Node('flood_qos_readers', context=ctx)
        writers = Node('flood_qos_writers', context=ctx)
        for name, qos in READERS.items():
            readers.create_subscription(JointState, f'/flood_qos/{name}', lambda m: None, qos)
        pubs = {(w, r): writers.create_publisher(JointState, f'/flood_qos/{r}', qos)
                for w, qos in WRITERS.items() for r in READERS}
        ex.add_node(readers)
        ex.add_node(writers)
        expected = {}
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
            expected = {k: _compatible_readers(writers, f'/flood_qos/{k[1]}', WRITERS[k[0]])
                        for k in pubs}
            if all(writers.count_subscribers(f'/flood_qos/{r}') == 1 for r in READERS) and all(
                    p.get_subscription_count() == expected[k] for k, p in pubs.items()):
                break
        time.sleep(0.5)  # and no later match changes it
        ex.spin_once(timeout_sec=0.1)
        matched = {k: p.get_subscription_count() for k, p in pubs.items()}
        assert matched == expected
        # what the rule must say: the lease watcher refuses writers without a lease, the
        # latched reader volatile writers, reliable readers best-effort writers
        assert expected[('default', 'watch')] == 0 and expected[('lease', 'watch')] == 1
        assert expected[('default', 'join')] == 0 and expected[('best_effort', 'state')] == 0
        assert expected[('default', 'state')] == 1 and expected[('best_effort', 'watch')] == 0
