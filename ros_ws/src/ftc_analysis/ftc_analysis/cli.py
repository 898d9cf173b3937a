"""ftc-sim: the reference simulation from the command line.

    ftc-sim SCENARIO.yaml [--out DIR] [--set key=value ...]
    ftc-sim sweep-delay [--duration 100] [--grid 0,0.01,...] [--out FILE]
    ftc-sim table [--duration 100] [--out FILE]
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys

import yaml

from .metrics import PAPER_TABLE1, run_summary
from .progress import Progress
from .scenario import ScenarioError, from_dict, load
from .sim import simulate

SWEEP_GRID = (0.0, 0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0,
              1.1, 1.2, 1.3, 1.4, 1.5)


def _parse_set(pairs) -> dict:
    out = {}
    for pair in pairs or []:
        key, _, value = pair.partition('=')
        if not _:
            raise ScenarioError(f'--set takes key=value, got {pair!r}')
        out[key] = yaml.safe_load(value)
    return out


def cmd_run(args) -> int:
    scn = load(args.scenario)
    if args.set:
        scn = scn.with_changes(**_parse_set(args.set))
    if args.quiet:
        result = simulate(scn)
    else:
        # total: plant time [s]; simulate() reports the fraction done about every 5 %
        with Progress(scn.name, float(scn['duration']), 's') as bar:
            result = simulate(scn, progress=lambda f: bar.update_to(f * float(scn['duration'])))
            simulated = min(result.t[-1] + (result.t[1] - result.t[0] if len(result.t) > 1
                                            else 0.0), scn['duration'])
            bar.close('bounded' if result.diverged_at is None else
                      f'diverged at {result.diverged_at:.3f} s', done=float(simulated))
    summary = run_summary(result)
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        result.save_npz(os.path.join(args.out, 'timeseries.npz'))
        with open(os.path.join(args.out, 'metrics.json'), 'w') as f:
            json.dump(summary, f, indent=2)
    tr = summary['tracking']
    st = summary['stability']
    c = scn['controller']
    print(f"{scn.name}: {c['type']} ({c['feedforward']} feed-forward), delay compensation "
          f"{c['delay_compensation']}, td = {scn['network']['delay']:g} s, fault case "
          f"{scn['plant']['fault_case']} ({scn['plant']['fault_case3_form']}), f_hat "
          f"{scn['fault_estimate']}")
    print(f"  tracking error at {tr['sample_rate_hz']:.0f} Hz: mean {tr['mean_abs_error']:.4f} "
          f"rad, norm {tr['norm_error']:.3f} rad, RMS {tr['rms_error'][0]:.4f} / "
          f"{tr['rms_error'][1]:.4f}, max {tr['max_abs_error'][0]:.4f} / "
          f"{tr['max_abs_error'][1]:.4f} rad")
    print('  bounded over the run' if st['bounded'] else
          f"  DIVERGED at t = {st['diverged_at']:.3f} s (tracking error above "
          f"{scn['divergence']['tracking_error']:g} rad)")
    print(f"  real-time factor {summary['real_time_factor']:.1f} "
          f"({summary['wall_time_s']:.2f} s wall)")
    return 0


SWEEP_CONFIGS = (('pd_comp', 'corrected'), ('pd_comp', 'printed'), ('pdsmc', 'corrected'))


def sweep_delay(duration: float, grid, base: dict | None = None, progress=None,
                configs=SWEEP_CONFIGS, compensations=('none', 'predictor'),
                sources=(None,)) -> list[dict]:
    """For each controller, delay compensation and fault-estimate source (None: the base
    scenario's): the largest td on the grid such that it and every smaller grid value stay
    bounded, and the first unbounded td.

    progress(done, note): `done` of the len(configs) * len(compensations) * len(sources) *
    len(grid) grid points settled [runs] (fractional during a run; the points past a series'
    first unbounded td count as settled, unrun)."""
    rows = []
    settled = 0
    for kind, ff in configs:
        for comp in compensations:
            for source in sources:
                largest, first_bad = None, None
                for i, td in enumerate(grid):
                    changes = {'duration': duration, 'controller.type': kind,
                               'controller.feedforward': ff,
                               'controller.delay_compensation': comp,
                               'network.delay': float(td), 'name': f'{kind}-{ff}-{comp}-td{td:g}'}
                    if source is not None:
                        changes['fault_estimate'] = source
                    scn = from_dict(base).with_changes(**changes)
                    what = f"{kind} {ff} {comp} {scn['fault_estimate']} td={td:g}"
                    res = simulate(scn, progress=None if progress is None else
                                   lambda f, at=settled, w=what: progress(at + f, w))
                    bounded = res.diverged_at is None
                    if bounded:
                        largest = td
                    else:
                        first_bad = td
                    # past the first unbounded td nothing of this series is run
                    settled += 1 if bounded else len(grid) - i
                    if progress:
                        progress(float(settled), f"{what}: {'bounded' if bounded else 'diverged'}")
                    if not bounded:
                        break
                rows.append({'controller': kind, 'feedforward': ff, 'delay_compensation': comp,
                             'fault_estimate': scn['fault_estimate'],
                             'largest_bounded_td': largest, 'first_unbounded_td': first_bad})
    return rows


def cmd_sweep(args) -> int:
    grid = [float(v) for v in args.grid.split(',')] if args.grid else list(SWEEP_GRID)
    base = load(args.scenario).data if args.scenario else None
    configs = SWEEP_CONFIGS
    if args.controllers:
        configs = [c for c in SWEEP_CONFIGS if c[0] in args.controllers.split(',')]
    compensations = tuple(args.compensations.split(','))
    sources = tuple(args.fault_estimates.split(',')) if args.fault_estimates else (None,)
    # at most this many simulations: a series stops at its first unbounded td
    bar = None if args.quiet else Progress(
        'ftc-sim sweep-delay', len(configs) * len(compensations) * len(sources) * len(grid),
        'runs')
    with bar or contextlib.nullcontext():
        rows = sweep_delay(args.duration, grid, base,
                           progress=None if bar is None else bar.update_to,
                           configs=configs, compensations=compensations, sources=sources)
    print(f'largest td [s] on the grid {grid} staying bounded over {args.duration:g} s:')
    print(f"{'controller':10s} {'feed-forward':12s} {'compensation':12s} {'f_hat':15s} "
          f"{'bounded up to':>14s} {'diverges at':>12s}")
    for r in rows:
        lb = '-' if r['largest_bounded_td'] is None else f"{r['largest_bounded_td']:g}"
        fb = '-' if r['first_unbounded_td'] is None else f"{r['first_unbounded_td']:g}"
        print(f"{r['controller']:10s} {r['feedforward']:12s} {r['delay_compensation']:12s} "
              f"{r['fault_estimate']:15s} {lb:>14s} {fb:>12s}")
    if args.out:
        with open(args.out, 'w') as f:
            json.dump(rows, f, indent=2)
    return 0


TABLE_RUNS = (
    # (label, controller, feed-forward, td, delay compensation)
    ('PD+comp (corrected)', 'pd_comp', 'corrected', 0.0, 'none'),
    ('PD+comp (printed)', 'pd_comp', 'printed', 0.0, 'none'),
    ('PDSMC', 'pdsmc', 'corrected', 0.0, 'none'),
    ('PD+comp (corrected)', 'pd_comp', 'corrected', 0.5, 'none'),
    ('PDSMC', 'pdsmc', 'corrected', 0.5, 'none'),
    ('PD+comp (corrected)', 'pd_comp', 'corrected', 0.5, 'predictor'),
    ('PD+comp (printed)', 'pd_comp', 'printed', 0.5, 'predictor'),
    ('PDSMC', 'pdsmc', 'corrected', 0.5, 'predictor'),
)


def cmd_table(args) -> int:
    """Table 1 of the paper and its delayed variants, from the reference simulation."""
    base = load(args.scenario).data if args.scenario else None
    rows = []
    bar = None if args.quiet else Progress('ftc-sim table', len(TABLE_RUNS), 'runs')
    with bar or contextlib.nullcontext():
        for i, (label, kind, ff, td, comp) in enumerate(TABLE_RUNS):
            scn = from_dict(base).with_changes(**{
                'duration': args.duration, 'controller.type': kind,
                'controller.feedforward': ff, 'controller.delay_compensation': comp,
                'network.delay': td, 'fault_estimate': 'oracle',
                'name': f'{kind}-{ff}-{comp}-td{td:g}'})
            # fractional runs during a run: a steady ETA over only len(TABLE_RUNS) steps
            res = simulate(scn, progress=None if bar is None else
                           lambda f, i=i, n=scn.name: bar.update_to(i + f, n))
            s = run_summary(res)
            rows.append((label, kind, td, comp, s))
            if bar is not None:
                bar.update_to(float(i + 1), f'{scn.name}: done (real-time factor '
                              f'{s["real_time_factor"]:.1f})')
    print(f'Fault case 3 (printed), oracle fault estimate, {args.duration:g} s, error sampled '
          'at 1 kHz (mean = mean |e|, norm = 2-norm of all samples, rad):')
    print(f"{'controller':22s} {'td [s]':>6s} {'compensation':12s} {'mean':>8s} {'norm':>9s} "
          f"{'RMS j1':>8s} {'RMS j2':>8s}  {'paper mean / norm':18s} result")
    for label, kind, td, comp, s in rows:
        tr, st = s['tracking'], s['stability']
        paper = (f"{PAPER_TABLE1[kind]['mean']:.4f} / {PAPER_TABLE1[kind]['norm']:.3f}"
                 if td == 0.0 else '')
        result = 'bounded' if st['bounded'] else f"diverged at {st['diverged_at']:.2f} s"
        print(f"{label:22s} {td:6g} {comp:12s} {tr['mean_abs_error']:8.4f} "
              f"{tr['norm_error']:9.3f} {tr['rms_error'][0]:8.4f} {tr['rms_error'][1]:8.4f}  "
              f'{paper:18s} {result}')
    if args.out:
        with open(args.out, 'w') as f:
            json.dump([dict(label=r[0], td=r[2], compensation=r[3], **r[4]) for r in rows], f,
                      indent=2)
    return 0


def sim_main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == 'campaign':
        from .campaign import main as campaign_main
        return campaign_main(argv[1:])
    if argv and argv[0] == 'table':
        ap = argparse.ArgumentParser(prog='ftc-sim table')
        ap.add_argument('--scenario', help='base scenario (default: the paper defaults)')
        ap.add_argument('--duration', type=float, default=100.0)
        ap.add_argument('--out', help='write the rows as JSON')
        ap.add_argument('--quiet', action='store_true')
        handler, args = cmd_table, ap.parse_args(argv[1:])
    elif argv and argv[0] == 'sweep-delay':
        ap = argparse.ArgumentParser(prog='ftc-sim sweep-delay')
        ap.add_argument('--scenario', help='base scenario (default: the paper defaults)')
        ap.add_argument('--duration', type=float, default=100.0)
        ap.add_argument('--grid', help='comma-separated td values [s]')
        ap.add_argument('--controllers', help='comma-separated: pd_comp, pdsmc (default both)')
        ap.add_argument('--compensations', default='none,predictor',
                        help='comma-separated delay compensations (default none,predictor)')
        ap.add_argument('--fault-estimates',
                        help="comma-separated sources, e.g. oracle,delayed_oracle,observer "
                             "(default: the scenario's)")
        ap.add_argument('--out', help='write the table as JSON')
        ap.add_argument('--quiet', action='store_true')
        handler, args = cmd_sweep, ap.parse_args(argv[1:])
    else:
        ap = argparse.ArgumentParser(prog='ftc-sim', description='reference simulation')
        ap.add_argument('scenario')
        ap.add_argument('--out', help='directory for timeseries.npz and metrics.json')
        ap.add_argument('--set', action='append', metavar='KEY=VALUE',
                        help='override a scenario key, e.g. --set network.delay=0.2')
        ap.add_argument('--quiet', action='store_true')
        handler, args = cmd_run, ap.parse_args(argv)
    try:
        return handler(args)
    except ScenarioError as exc:
        print(f'ftc-sim: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    raise SystemExit(sim_main())
