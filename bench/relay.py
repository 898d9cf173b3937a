"""Benchmark of relay_node (td = 0.5 s, wall clock, its own process) against a zero-delay
pass-through node, in the same run: 1 kHz JointState from a separate publisher process, read
by a subscriber in this process.

Run: source scripts/env.sh && python bench/relay.py [--seconds 60]
(FTC_EXECUTOR=events to run the relay and the pass-through on rclpy's EventsExecutor.)
Prints messages in and out, the delay error (arrival - publish stamp - td) median / p99 / max,
and the CPU share of the relay (or pass-through) process.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

sys.path.insert(0, os.path.dirname(__file__))
from _common import cpu_seconds, fmt, node_exe, stats_ms, stop  # noqa: E402

from ftc_common.stamps import stamp_to_ns  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


class Sink(Node):
    def __init__(self, topic: str):
        super().__init__('bench_relay_sink')
        self.lat: list[float] = []
        self.create_subscription(JointState, topic, self._on, QoSProfile(
            depth=1000, reliability=ReliabilityPolicy.RELIABLE))

    def _on(self, msg):
        self.lat.append(time.time() - stamp_to_ns(msg.header.stamp) * 1e-9)


def run_case(middle: list[str], seconds: float, td: float) -> dict:
    rclpy.init()
    sink = Sink('/bench_out')
    ex = SingleThreadedExecutor()
    ex.add_node(sink)
    spinner = threading.Thread(target=ex.spin, daemon=True)
    spinner.start()
    mid = subprocess.Popen(middle, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    pub = subprocess.Popen([sys.executable, os.path.join(HERE, '_publisher.py'), '/bench_in',
                            str(seconds)], stdout=subprocess.PIPE, text=True)
    time.sleep(2.0)
    c0, w0 = cpu_seconds(mid.pid), time.monotonic()
    sent = int(pub.communicate()[0].strip())
    c1, w1 = cpu_seconds(mid.pid), time.monotonic()
    deadline = time.monotonic() + td + 5.0
    while len(sink.lat) < sent and time.monotonic() < deadline:
        time.sleep(0.05)
    stop(mid)
    lat = np.array(sink.lat)
    ex.shutdown()
    spinner.join(timeout=5.0)  # (a spin thread alive at exit aborts the interpreter)
    sink.destroy_node()
    rclpy.try_shutdown()
    return {'in': sent, 'out': len(lat), 'error_ms': stats_ms(np.abs(lat - td)),
            'cpu_share': (c1 - c0) / (w1 - w0)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=60.0)
    ap.add_argument('--delay', type=float, default=0.5)
    a = ap.parse_args()
    relay = [node_exe('netdelay_relay', 'relay_node'), '--ros-args',
             '-p', 'input_topic:=/bench_in', '-p', 'output_topic:=/bench_out',
             '-p', f'delay:={a.delay}', '-p', 'use_wall_clock:=true',
             '-p', 'message_type:=sensor_msgs/msg/JointState']
    passthrough = [sys.executable, os.path.join(HERE, '_passthrough.py'), '/bench_in',
                   '/bench_out']
    base = run_case(passthrough, a.seconds, 0.0)
    rel = run_case(relay, a.seconds, a.delay)
    print(f'bench/relay.py: {a.seconds:g} s at 1 kHz, td = {a.delay:g} s, wall clock, '
          f"transports {os.environ.get('FASTDDS_BUILTIN_TRANSPORTS', 'default')}, executor "
          f"{os.environ.get('FTC_EXECUTOR', 'single_threaded')}")
    print(f"{'':12s} {'in':>6s} {'out':>6s}   {'|arrival - stamp - td| [ms]':>36s} {'CPU':>6s}")
    for name, r in (('pass-through', base), ('relay', rel)):
        print(f"{name:12s} {r['in']:6d} {r['out']:6d}   {fmt(r['error_ms'])}  "
              f"{100 * r['cpu_share']:5.1f}%")
    print(f"relay - pass-through: median {rel['error_ms']['median'] - base['error_ms']['median']:+.3f}"
          f" ms, p99 {rel['error_ms']['p99'] - base['error_ms']['p99']:+.3f} ms; lost "
          f"{rel['in'] - rel['out']}")


if __name__ == '__main__':
    main()
