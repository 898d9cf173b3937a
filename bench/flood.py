"""Floods against the undisturbed loop: how much 1 kHz of bad messages on each input topic in
turn disturbs the tracking of the five-process wall-clock graph (the graph and the floods of
tests/test_fault_injection.py, which asserts what must hold: every bad message counted where
it arrived, no node dead, every command applied, the loop not lost).

    python bench/flood.py [--runs 2] [--seconds 3] [--json OUT.json]

Runs the graph --runs times undisturbed and once flooded, one after another, and prints per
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
    ap.add_argument('--json', type=Path, help='also write the figures here')
    args = ap.parse_args(argv)
    if args.runs < 1 or not args.seconds > 0:
        ap.error('--runs must be at least 1 and --seconds > 0')
    with tempfile.TemporaryDirectory(prefix='ftc_flood_') as tmp:
        cleans = [wg.flood_run(Path(tmp) / f'clean{i}', False, args.seconds)
                  for i in range(args.runs)]
        flooded = wg.flood_run(Path(tmp) / 'flood', True, args.seconds)
    windows = wg.flood_windows(flooded)
    figures = {}
    for topic, w in windows.items():
        reference = np.max([wg.rms(c, *w) for c in cleans], axis=0)
        figures[topic] = {
            'ratio': (wg.rms(flooded, *w) / reference).round(2).tolist(),
            'flooded_mrad': (wg.rms(flooded, *w) * 1e3).round(1).tolist(),
            'undisturbed_mrad': [(wg.rms(c, *w) * 1e3).round(1).tolist() for c in cleans],
            'commanded': round(wg.commanded(flooded, *w), 4),
            'commanded_undisturbed': round(min(wg.commanded(c, *w) for c in cleans), 4)}
    print(f'{"flooded topic":34s} {"RMS ratio q1 / q2":>18s}  {"ticks commanded":>16s}  '
          'flooded, undisturbed [mrad]')
    for topic, f in figures.items():
        print(f'{topic:34s} {f["ratio"][0]:8.2f} / {f["ratio"][1]:<7.2f}  '
              f'{100 * f["commanded"]:6.1f} / {100 * f["commanded_undisturbed"]:5.1f} %  '
              f'{f["flooded_mrad"]}, {f["undisturbed_mrad"]}')
    print(f'plant {flooded["plant"]["state"]}, rejected {flooded["plant"]["commands_rejected"]}')
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
