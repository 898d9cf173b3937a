"""Bench baseline: republishes raw JointState from argv[1] to argv[2] in its callback
(executor from FTC_EXECUTOR, like the nodes)."""
from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from ftc_common.spin import make_executor, release


def main() -> None:
    rclpy.init()
    node = Node('bench_passthrough')
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(JointState, sys.argv[2], qos)
    node.create_subscription(JointState, sys.argv[1], pub.publish, qos, raw=True)
    executor = make_executor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        release(executor, node)


if __name__ == '__main__':
    main()
