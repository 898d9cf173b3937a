"""Benchmark of plant_node at 1 kHz against a bare rclpy 1 kHz timer, in the same run.

Run: source scripts/env.sh && python bench/plant.py [--seconds 20]
(FTC_EXECUTOR=events runs both the plant and the bare timer on rclpy's EventsExecutor.)
Prints, for the plant (wall clock, its own process, observed by this process over DDS) and for
the baseline timer: achieved rate, period error (median, p99, max), the plant's worst lag of
simulated time behind wall time, CPU share of one core; then the real-time factor of the plant in
sim time as fast as it can.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

sys.path.insert(0, os.path.dirname(__file__))
from _common import cpu_seconds, fmt, node_exe, start, stats_ms, stop  # noqa: E402

from ftc_common.stamps import stamp_to_ns  # noqa: E402
from ftc_common.qos import STATE_QOS  # noqa: E402


def measure_baseline(seconds: float) -> dict:
    proc = subprocess.Popen([sys.executable, os.path.join(os.path.dirname(__file__),
                                                          '_bare_timer.py'), str(seconds)],
                            stdout=subprocess.PIPE, text=True)
    time.sleep(1.0)
    c0, w0 = cpu_seconds(proc.pid), time.monotonic()
    time.sleep(seconds - 2.0)
    c1, w1 = cpu_seconds(proc.pid), time.monotonic()
    times = np.array(json.loads(proc.communicate()[0])['times'])
    times = times[times > times[0] + 1.0]
    return {'rate_hz': (len(times) - 1) / (times[-1] - times[0]),
            'period_error_ms': stats_ms(np.abs(np.diff(times) - 1e-3)),
            'cpu_share': (c1 - c0) / (w1 - w0)}


class Observer(Node):
    def __init__(self):
        super().__init__('bench_plant_observer')
        self.arrivals: list[float] = []
        self.lag_s: list[float] = []
        self.max_lag_steps = 0
        self.create_subscription(JointState, '/joint_states', self._on_state, STATE_QOS)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)

    def _on_state(self, msg):
        now = time.time()
        self.arrivals.append(time.monotonic())
        self.lag_s.append(now - stamp_to_ns(msg.header.stamp) * 1e-9)

    def _on_diag(self, msg):
        for s in msg.status:
            for kv in s.values:
                if kv.key == 'max_lag_steps':
                    self.max_lag_steps = max(self.max_lag_steps, int(kv.value))


def measure_plant(seconds: float) -> dict:
    rclpy.init()
    obs = Observer()
    ex = SingleThreadedExecutor()
    ex.add_node(obs)
    spinning = threading.Thread(target=ex.spin, daemon=True)
    spinning.start()
    proc = start([node_exe('manip_plant', 'plant_node'), '--ros-args', '-p', 'fault_case:=3'])
    time.sleep(2.0)  # discovery
    n0 = len(obs.arrivals)
    c0, w0 = cpu_seconds(proc.pid), time.monotonic()
    time.sleep(seconds)
    c1, w1 = cpu_seconds(proc.pid), time.monotonic()
    arrivals = np.array(obs.arrivals[n0:])
    lag = np.array(obs.lag_s[n0:])
    stop(proc)
    ex.shutdown()
    obs.destroy_node()
    rclpy.try_shutdown()
    return {'rate_hz': (len(arrivals) - 1) / (arrivals[-1] - arrivals[0]),
            'period_error_ms': stats_ms(np.abs(np.diff(arrivals) - 1e-3)),
            'stamp_to_arrival_ms': stats_ms(lag),
            'plant_max_lag_steps': obs.max_lag_steps,
            'cpu_share': (c1 - c0) / (w1 - w0)}


def measure_fast(sim_seconds: float) -> float:
    t0 = time.monotonic()
    subprocess.run([node_exe('manip_plant', 'plant_node'), '--ros-args', '-p', 'sim_time:=true',
                    '-p', 'real_time_factor:=0.0', '-p', f'duration:={sim_seconds}', '-p',
                    'fault_case:=3'], check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return sim_seconds / (time.monotonic() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=20.0)
    a = ap.parse_args()
    base = measure_baseline(a.seconds)
    plant = measure_plant(a.seconds)
    rtf = measure_fast(a.seconds)
    print(f'bench/plant.py: {a.seconds:g} s at 1 kHz, wall clock, executor '
          f"{os.environ.get('FTC_EXECUTOR', 'single_threaded')}")
    print(f"{'':10s} {'rate [Hz]':>10s} {'period error [ms]':>40s} {'CPU':>6s}")
    for name, r in (('bare timer', base), ('plant', plant)):
        print(f"{name:10s} {r['rate_hz']:10.1f}   {fmt(r['period_error_ms'])}  "
              f"{100 * r['cpu_share']:5.1f}%")
    print(f"rate ratio plant/bare {plant['rate_hz'] / base['rate_hz']:.3f}; p99 ratio "
          f"{plant['period_error_ms']['p99'] / base['period_error_ms']['p99']:.3f}")
    print(f"plant: stamp-to-arrival {fmt(plant['stamp_to_arrival_ms'])} ms; worst lag of "
          f"physics behind wall time {plant['plant_max_lag_steps']} steps (caught up after)")
    print(f'plant in sim time, as fast as possible: real-time factor {rtf:.2f}')


if __name__ == '__main__':
    main()
