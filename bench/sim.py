"""The reference simulation's speed, and where its time goes (the compiled loop, measured).

    python bench/sim.py [--duration 100] [--rate 1000] [--repeat 3] [--profile]

Runs ftc-sim's loop (ftc_analysis.sim.simulate) on fault case 3 (printed), PDSMC with the
predictor at td = 0.5 s, compensating the certified observer's estimate with jump detection,
samples and control at --rate (the goal: a real-time factor of at least 100 at 1 kHz,
goal 300), and the same with the true fault (no observer): each in the compiled loop
(ftc_analysis.fastloop, what simulate() runs) --repeat times, and once in the interpreted loop
(simulate(fast=False)), in the same invocation; prints the real-time factors, their ratio and
the largest difference between the two loops' states and commands (they compute the same
numbers). --profile adds a cProfile breakdown of the interpreted observer run: the share of
its time in each package, counting a function's own time where it is defined, and the calls
per simulated physics step.
"""
from __future__ import annotations

import argparse
import cProfile
import pstats
from collections import defaultdict

import numpy as np

from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate

PACKAGES = ('manip_model', 'manip_plant', 'netdelay_relay', 'fault_observer', 'ftc_controller',
            'ftc_analysis', 'ftc_common', 'numpy', 'numba')


def scenario(duration: float, rate: float, source: str) -> dict:
    return {'name': f'bench_sim_{source}', 'duration': duration,
            'rates': {'physics': 1000.0, 'publish': rate, 'control': rate},
            'plant': {'fault_case': 3, 'fault_case3_form': 'printed'},
            'network': {'delay': 0.5},
            'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
            'fault_estimate': source,
            'observer': {'design': 'certified', 'jump_detection': True}}


def package_of(filename: str) -> str:
    for name in PACKAGES:
        if f'/{name}/' in filename:
            return name
    return 'python (builtins, stdlib)' if filename.startswith(('~', '<')) or \
        '/lib/python3' in filename else 'other'


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('--duration', type=float, default=100.0, help='plant time [s]')
    ap.add_argument('--rate', type=float, default=1000.0, help='sample and control rate [Hz]')
    ap.add_argument('--repeat', type=int, default=3, help='compiled runs per source')
    ap.add_argument('--profile', action='store_true')
    args = ap.parse_args()
    simulate(from_dict(scenario(1.0, args.rate, 'observer')))  # compile (numba) and warm up
    print(f'bench/sim.py: fault case 3, PDSMC + predictor, td = 0.5 s, {args.rate:g} Hz, '
          f'{args.duration:g} s of plant time')
    for source in ('observer', 'oracle'):
        scn = from_dict(scenario(args.duration, args.rate, source))
        fast = [simulate(scn) for _ in range(args.repeat)]
        ref = simulate(scn, fast=False)
        walls = sorted(r.wall_time for r in fast)
        diff = max(float(np.max(np.abs(fast[0].q - ref.q))),
                   float(np.max(np.abs(fast[0].u - ref.u))))
        median = walls[len(walls) // 2]
        print(f'  f_hat {source:8s}: compiled loop {median:6.3f} s wall (median of '
              f'{len(walls)}: {", ".join(f"{w:.3f}" for w in walls)}), real-time factor '
              f'{args.duration / median:6.1f}; interpreted loop {ref.wall_time:6.2f} s, '
              f'{ref.real_time_factor:5.2f}; ratio {ref.wall_time / median:5.1f}x; largest '
              f'difference in q, u {diff:.1e} (goal >= 100, stretch 300; equal to 1e-9)')
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        simulate(from_dict(scenario(args.duration, args.rate, 'observer')), fast=False)
        prof.disable()
        stats = pstats.Stats(prof)
        own, calls = defaultdict(float), defaultdict(int)
        for (filename, _, _), (_, ncalls, tottime, _, _) in stats.stats.items():
            own[package_of(filename)] += tottime
            calls[package_of(filename)] += ncalls
        total = sum(own.values())
        steps = args.duration * 1000.0
        print(f'  profiled observer run: {total:.1f} s of own time (cProfile slows it down); '
              'by package: share, calls per physics step')
        for name, t in sorted(own.items(), key=lambda kv: -kv[1]):
            print(f'    {name:28s} {100 * t / total:5.1f} %  {calls[name] / steps:8.1f}')
        print(f'    all                          100.0 %  {sum(calls.values()) / steps:8.1f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
