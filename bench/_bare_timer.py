"""Baseline for bench/plant.py and bench/graph.py: an rclpy node whose timer (1 kHz, or the rate
in Hz given after the duration) does nothing but note the time."""
from __future__ import annotations

import json
import sys
import time

import rclpy
from rclpy.node import Node

from ftc_common.spin import make_executor, release


def main() -> None:
    duration = float(sys.argv[1])
    rclpy.init()
    node = Node('bare_timer')
    times: list[float] = []
    rate = float(sys.argv[2]) if len(sys.argv) > 2 else 1000.0
    node.create_timer(1.0 / rate, lambda: times.append(time.monotonic()))
    executor = make_executor()
    executor.add_node(node)
    end = time.monotonic() + duration
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.1)
    json.dump({'times': times}, sys.stdout)
    release(executor, node)


if __name__ == '__main__':
    main()
