"""A DDS hop timed by ping-pong (tests/test_two_hosts.py): `echo` sends back every JointState it
gets on /ftc_ping on /ftc_pong until SIGINT; `ping` sends COUNT messages one at a time, each
once the previous one came back, and prints one JSON line: {"sent": n, "received": n,
"one_way_s": [round trip / 2 per message, s]}. Reliable QoS both ways, as the graph's data.

    python tests/_pingpong.py echo
    python tests/_pingpong.py ping [--count 300] [--timeout 60]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def echo() -> int:
    rclpy.init(domain_id=int(os.environ.get('ROS_DOMAIN_ID', '0')))
    node = Node('ftc_pong')
    pub = node.create_publisher(JointState, '/ftc_pong', QOS)
    node.create_subscription(JointState, '/ftc_ping', pub.publish, QOS)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass  # SIGINT: the test is done with us
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def ping(count: int, timeout: float) -> int:
    rclpy.init(domain_id=int(os.environ.get('ROS_DOMAIN_ID', '0')))
    node = Node('ftc_ping')
    pub = node.create_publisher(JointState, '/ftc_ping', QOS)
    got: list[str] = []
    node.create_subscription(JointState, '/ftc_pong', lambda m: got.append(m.header.frame_id),
                             QOS)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    deadline = time.monotonic() + timeout

    def exchange(tag: str, wait: float) -> float | None:
        """Send one message tagged `tag`; its round trip [s], or None if none within `wait`."""
        msg = JointState(name=['joint1', 'joint2'], position=[0.1, 0.2], velocity=[0.0, 0.0],
                         effort=[1.0, 2.0])
        msg.header.frame_id = tag
        got.clear()
        t0 = time.perf_counter()
        pub.publish(msg)
        end = time.monotonic() + wait
        while tag not in got:
            if time.monotonic() > end:
                return None
            ex.spin_once(timeout_sec=0.05)
        return time.perf_counter() - t0

    # until one comes back both ways are matched (a reliable message sent before the echo's
    # reader is discovered is not kept for it); these are not counted
    k = 0
    while exchange(f'warm{k}', 0.5) is None:
        k += 1
        if time.monotonic() > deadline:
            print(json.dumps({'sent': 0, 'received': 0, 'one_way_s': [],
                              'error': 'no echo'}))
            return 1
    for i in range(20):  # past the first exchanges' allocations
        exchange(f'warm-{i}', 2.0)
    one_way: list[float] = []
    for i in range(count):
        rtt = exchange(str(i), max(0.1, min(5.0, deadline - time.monotonic())))
        if rtt is not None:
            one_way.append(rtt / 2.0)
    print(json.dumps({'sent': count, 'received': len(one_way), 'one_way_s': one_way}),
          flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('role', choices=('echo', 'ping'))
    ap.add_argument('--count', type=int, default=300)
    ap.add_argument('--timeout', type=float, default=60.0, help='wall seconds in all')
    args = ap.parse_args(argv)
    return echo() if args.role == 'echo' else ping(args.count, args.timeout)


if __name__ == '__main__':
    sys.exit(main())
