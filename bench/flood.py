"""Floods against the undisturbed loop: how much 1 kHz of bad messages on each input topic in
turn disturbs the tracking of the five-process wall-clock graph (the graph and the floods of
tests/test_fault_injection.py, which asserts what must hold: every bad message counted where
it arrived, no node dead, every command applied, the loop not lost).

    python bench/flood.py [--runs 2] [--seconds 3] [--qos lease,default] [--json OUT.json]

Runs the graph --runs times undisturbed and once flooded per flooder QoS (--qos: the graph's
own writer QoS with its lease, rclpy's default, or both; ftc_bringup.flood), one after
another, and prints per
flooded topic the tracking RMS in its window (the median of five pieces, so that one stall of
the machine does not count as the flood's) flooded / undisturbed (the worse of the undisturbed
runs: two wall-clock runs of this 100 Hz sliding-mode loop differ by up to 2x, uniformly over
the run), q1 / q2, the RMS of each run in mrad, and the share of the window's control ticks
that sent a command, flooded and undisturbed (the lowest of the undisturbed runs).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests'))
import _wallgraph as wg  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=2, help='undisturbed runs (default 2)')
    ap.add_argument('--seconds', type=float, default=wg.FLOOD_EACH,
                    help=f'each topic\'s flood [s] (default {wg.FLOOD_EACH:g}, the test\'s)')
    ap.add_argument('--qos', default='lease',
                    help="the flooder's writer QoS, comma-separated: lease, default "
                         "(default: lease)")
    ap.add_argument('--json', type=Path, help='also write the figures here')
    args = ap.parse_args(argv)
    qos = [q for q in args.qos.split(',') if q]
    if args.runs < 1 or not args.seconds > 0:
        ap.error('--runs must be at least 1 and --seconds > 0')
    if not qos or set(qos) - {'lease', 'default'}:
        ap.error('--qos takes lease, default or both')
    with tempfile.TemporaryDirectory(prefix='ftc_flood_') as tmp:
        cleans = [wg.flood_run(Path(tmp) / f'clean{i}', False, args.seconds)
                  for i in range(args.runs)]
        floods = {q: wg.flood_run(Path(tmp) / f'flood_{q}', True, args.seconds, q)
                  for q in qos}
    figures = {q: _figures(flooded, cleans) for q, flooded in floods.items()}
    for q, table in figures.items():
        print(f'flooder QoS {q}:')
        print(f'{"flooded topic":34s} {"RMS ratio q1 / q2":>18s}  {"ticks commanded":>16s}  '
              'flooded, undisturbed [mrad]')
        for topic, f in table.items():
            print(f'{topic:34s} {f["ratio"][0]:8.2f} / {f["ratio"][1]:<7.2f}  '
                  f'{100 * f["commanded"]:6.1f} / {100 * f["commanded_undisturbed"]:5.1f} %  '
                  f'{f["flooded_mrad"]}, {f["undisturbed_mrad"]}')
        plant = floods[q]['plant']
        print(f'plant {plant["state"]}, rejected {plant["commands_rejected"]}')
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1))
    return 0


def _figures(flooded: dict, cleans: list[dict]) -> dict:
    figures = {}
    for topic, w in wg.flood_windows(flooded).items():
        reference = np.max([wg.rms(c, *w) for c in cleans], axis=0)
        figures[topic] = {
            'ratio': (wg.rms(flooded, *w) / reference).round(2).tolist(),
            'flooded_mrad': (wg.rms(flooded, *w) * 1e3).round(1).tolist(),
            'undisturbed_mrad': [(wg.rms(c, *w) * 1e3).round(1).tolist() for c in cleans],
            'commanded': round(wg.commanded(flooded, *w), 4),
            'commanded_undisturbed': round(min(wg.commanded(c, *w) for c in cleans), 4)}
    return figures


if __name__ == '__main__':
    sys.exit(main())
