"""Cost of the fault observer: per-sample update (pure), observer_node CPU share at 1 kHz
input in its own process, and the LMI design time (cvxpy compile + Clarabel solve).

Run: source scripts/env.sh && python bench/observer.py [--seconds 20]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _common import cpu_seconds, node_exe, stop  # noqa: E402

from fault_observer.lmi import LMIInputs, design  # noqa: E402
from fault_observer.observer import FaultObserver  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=20.0)
    a = ap.parse_args()
    obs = FaultObserver()
    rng = np.random.default_rng(0)
    q = rng.normal(size=(20000, 2)) * 0.01
    c0 = time.perf_counter()
    for k in range(len(q)):
        obs.update(k * 1e-3, q[k], [1.0, 0.5])
    per_sample = (time.perf_counter() - c0) / len(q)
    t0 = time.perf_counter()
    d = design(LMIInputs.for_arm())
    t_design = time.perf_counter() - t0
    t0 = time.perf_counter()
    design(LMIInputs.for_arm())
    t_design2 = time.perf_counter() - t0
    node = subprocess.Popen([node_exe('fault_observer', 'observer_node')],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    pub = subprocess.Popen([sys.executable, os.path.join(HERE, '_publisher.py'),
                            '/joint_states_delayed', str(a.seconds)], stdout=subprocess.PIPE,
                           text=True)
    time.sleep(2.0)
    c0, w0 = cpu_seconds(node.pid), time.monotonic()
    sent = int(pub.communicate()[0].strip())
    c1, w1 = cpu_seconds(node.pid), time.monotonic()
    stop(node)
    print(f'bench/observer.py: update() {1e6 * per_sample:.1f} us per sample (pure Python), '
          f'{1e3 * per_sample:.1%} of a 1 ms period')
    print(f'observer_node at 1 kHz ({sent} samples in {a.seconds:g} s): CPU '
          f'{100 * (c1 - c0) / (w1 - w0):.1f} % of one core, executor '
          f"{os.environ.get('FTC_EXECUTOR', 'events')}")
    print(f'LMI design: first call {1e3 * t_design:.0f} ms (cvxpy compile + solve), second '
          f'{1e3 * t_design2:.0f} ms; Clarabel solve alone {1e3 * d.solve_time:.1f} ms')


if __name__ == '__main__':
    main()
