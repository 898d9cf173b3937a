"""Replay a recorded run into a fresh observer, many times, and count what arrives.

    python bench/replay_loss.py RUN_DIR [--trials 20] [--rate 10] [--hog] [--acked MS]
    python bench/replay_loss.py --record [...]

RUN_DIR is one scenario's directory of an ftc-run result (it holds bag/ and params/); with
--record, a 30 s lockstep run of 02_pdsmc_td05_predictor recorded for it first. Each
trial starts a fresh observer_node with the run's parameters, replays /joint_states_delayed
at --rate, and counts the estimates that come back against those in the bag; --hog keeps one
core busy meanwhile. Prints one line per trial and the number of lossless trials.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from rclpy.node import Node
from sensor_msgs.msg import JointState

from ftc_analysis.bagdata import read_run
from ftc_common.qos import LOSSLESS_QOS
from ftc_common.testing import NodeProcess, node_executable, ros_context, spin_until


def trial(run_dir: Path, rate: float, acked: float | None) -> tuple[int, int]:
    bag = run_dir / 'bag'
    n = len(read_run(bag).get('/fault_observer/fault_estimate').stamp)
    with ros_context() as (ctx, ex), NodeProcess(
            'fault_observer', 'observer_node',
            {'use_sim_time': False, 'max_stamp_offset': 0.0},  # bag stamps on a wall clock
            params_file=str(run_dir / 'params' / 'fault_observer.yaml')):
        node = Node('probe', context=ctx)
        got = []
        sub = node.create_subscription(JointState, '/fault_observer/fault_estimate', got.append,
                                       LOSSLESS_QOS)
        ex.add_node(node)
        if not spin_until(ex, lambda: sub.get_publisher_count() >= 1, 20.0):
            raise RuntimeError('observer did not come up')
        cmd = [node_executable('ftc_bringup', 'ftc-replay'), str(bag), '--topics',
               '/joint_states_delayed', '--rate', str(rate), '--wait-for-subscribers', '1',
               '--delay', '0.5']
        if acked is not None:
            cmd += ['--wait-for-all-acked', str(acked)]
        replay = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        spin_until(ex, lambda: len(got) >= n, 60.0)
        replay.wait(timeout=60)
    return len(got), n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('run_dir', type=Path, nargs='?')
    ap.add_argument('--record', action='store_true', help='record a 30 s run to replay first')
    ap.add_argument('--trials', type=int, default=20)
    ap.add_argument('--rate', type=float, default=10.0)
    ap.add_argument('--hog', action='store_true', help='keep one core busy')
    ap.add_argument('--acked', type=float, help='ftc-replay --wait-for-all-acked MS')
    args = ap.parse_args()
    if (args.run_dir is None) == (not args.record):
        ap.error('give RUN_DIR or --record')
    if args.record:
        out = Path(tempfile.mkdtemp(prefix='replay_loss-'))
        scenario = (Path(__file__).resolve().parent.parent / 'ros_ws' / 'src' / 'ftc_bringup'
                    / 'scenarios' / 'paper' / '02_pdsmc_td05_predictor.yaml')
        subprocess.run([node_executable('ftc_bringup', 'ftc-run'), '--out', str(out), '--set',
                        'duration=30', '--no-report', str(scenario)], check=True,
                       stdout=subprocess.DEVNULL)
        args.run_dir = out / 'pdsmc_td05_predictor'
    hog = (subprocess.Popen([sys.executable, '-c', 'while True: pass'])
           if args.hog else None)
    lossless = 0
    try:
        for i in range(args.trials):
            got, n = trial(args.run_dir, args.rate, args.acked)
            lossless += got == n
            print(f'trial {i + 1:2d}: {got}/{n}', flush=True)
    finally:
        if hog is not None:
            hog.kill()
    print(f'replay x{args.rate:g}{" with a CPU hog" if hog else ""} '
          f'(domain {os.environ.get("ROS_DOMAIN_ID", "0")}): {lossless} of {args.trials} '
          f'trials lossless')
    return 0 if lossless == args.trials else 1


if __name__ == '__main__':
    raise SystemExit(main())
