"""Bench helper: publishes JointState at 1 kHz on argv[1] for argv[2] s, stamped with the
system time of publication; prints how many it sent."""
from __future__ import annotations

import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState


def main() -> None:
    topic, duration = sys.argv[1], float(sys.argv[2])
    rclpy.init()
    node = Node('bench_publisher')
    pub = node.create_publisher(JointState, topic,
                                QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    msg = JointState(name=['joint1', 'joint2'], position=[0.0, 0.0], velocity=[0.0, 0.0],
                     effort=[0.0, 0.0])
    sent = [0]
    clock = node.get_clock()

    def tick():
        msg.header.stamp = clock.now().to_msg()
        msg.position = [float(sent[0]), 0.0]
        pub.publish(msg)
        sent[0] += 1
    while pub.get_subscription_count() == 0:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(1.0)
    node.create_timer(0.001, tick)
    end = time.monotonic() + duration
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(sent[0], flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
