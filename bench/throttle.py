"""The cost of a held-back log line: ftc_common.throttle.Throttled against rclpy's own
throttle_duration_sec, in one run (their ratio is the figure).

    python bench/throttle.py [--calls N]
"""
from __future__ import annotations

import argparse
import time

import rclpy
from rclpy.context import Context
from rclpy.node import Node

from ftc_common.throttle import Throttled


def per_call_us(fn, calls: int) -> float:
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--calls', type=int, default=20000)
    a = ap.parse_args()
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = Node('throttle_bench', context=ctx)
        logger = node.get_logger()
        ours = Throttled(logger.warn, period=3600.0)
        ours('first')
        logger.warn('first', throttle_duration_sec=3600.0)
        t_ours = per_call_us(lambda: ours('held back'), a.calls)
        t_rclpy = per_call_us(lambda: logger.warn('held back', throttle_duration_sec=3600.0),
                              max(a.calls // 10, 1))
        print(f'held-back line: Throttled {t_ours:.2f} us, rclpy throttle_duration_sec '
              f'{t_rclpy:.1f} us a call; ratio {t_rclpy / t_ours:.0f}x')
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


if __name__ == '__main__':
    main()
