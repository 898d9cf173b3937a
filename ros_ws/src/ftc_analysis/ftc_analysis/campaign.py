"""ftc-sim campaign: many reference simulations over a grid and/or seeded random draws of any
scenario keys, executed on Dask (dask.distributed), into one resumable table with maps.

    ftc-sim campaign CAMPAIGN.yaml [--out DIR] [--scheduler ADDRESS] [--workers N]

CAMPAIGN.yaml:

    name: delay_margin
    base: path/to/scenario.yaml       # optional; or `scenario:` with the keys inline
    set: {duration: 20.0}             # optional: changes to the base for every point
    grid:                             # optional: every combination of these values
      network.delay: [0.0, 0.25, 0.5]
      controller.type: [pdsmc, pd_comp]
      # a value that is a mapping sets its keys together; its `label` (optional) names it
      # in the table's column of the axis and in the figures, in place of its keys
      estimate: [{label: oracle, fault_estimate: oracle},
                 {label: paper gains, fault_estimate: observer, observer.gamma_a: 2.0}]
    random:                           # optional: `count` seeded draws per grid point
      count: 4
      seed: 1
      keys:
        network.jitter: {uniform: [0.0, 0.1]}
        plant.fault_scale: {choice: [0.5, 1.0, 1.5]}
    map: {x: network.delay, y: network.jitter}   # axes of the stability map

Each point is one `ftc_analysis.sim.simulate` of the base with its keys set: the same
runtimes the ROS nodes run. The table DIR/results.csv has one row per point: its id (a hash
of its inputs), every input key, and the metrics (bounded, diverged_at, tracking RMS per
joint, mean |e|). A row is appended as soon as its point finishes, and a re-run skips the
points already in the table, so an interrupted campaign resumes where it stopped; once every
point is in, the table is rewritten in the campaign's order, so that it is the same file
whatever cluster ran it and in whatever order the points finished. Without --scheduler, an
embedded LocalCluster of --workers processes (default: the cores); with it, an existing
cluster (`dask scheduler` and `dask worker ADDRESS` started elsewhere; the workers need this
installation on their path). Figures: DIR/stability_map.png (bounded / diverged over the
map's axes, colour = tracking RMS, one panel per combination of the inputs that are not
numbers, e.g. controller and estimate source) and DIR/delay_margin.png (RMS against
network.delay, one curve per such combination, diverged points marked), when the axes vary.
Each point runs the compiled loop (ftc_analysis.fastloop) when it can: a 100 s run at 1 kHz
takes about a second.
"""
from __future__ import annotations

import argparse
import csv
import hashlib
import itertools
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import yaml

from .scenario import ScenarioError, from_dict, load

# deterministic: the same table from any cluster (wall times are not kept)
METRICS = ('bounded', 'diverged_at', 'rms_error_1', 'rms_error_2', 'mean_abs_error')
DISTRIBUTIONS = ('uniform', 'choice')


def _draw(rng: np.random.Generator, key: str, spec) -> object:
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in DISTRIBUTIONS:
        raise ScenarioError(f'random key {key}: give {{uniform: [lo, hi]}} or '
                            f'{{choice: [v, ...]}}, got {spec!r}')
    kind, args = next(iter(spec.items()))
    if kind == 'uniform':
        lo, hi = (float(v) for v in args)
        if not lo <= hi:
            raise ScenarioError(f'random key {key}: uniform needs lo <= hi, got {args!r}')
        return float(rng.uniform(lo, hi))
    if not args:
        raise ScenarioError(f'random key {key}: choice needs values')
    return args[int(rng.integers(len(args)))]


LABEL = 'label'  # a bundle's name, not a scenario key


def _combo(grid: dict, values) -> dict:
    """One grid combination as {dotted key: value}; a value that is a mapping is a bundle of
    keys set together (e.g. one of several controllers: {controller.type: pdsmc,
    controller.delay_compensation: none}), and its `label`, if it has one, the value of the
    axis (a column of the table, not a scenario key: scenario_values leaves it out)."""
    out = {}
    for key, value in zip(grid, values):
        if isinstance(value, dict):
            out.update({k: v for k, v in value.items() if k != LABEL})
            if LABEL in value:
                out[key] = str(value[LABEL])
        else:
            out[key] = value
    return out


def labelled_axes(campaign: dict) -> dict[str, set]:
    """{axis: the keys its bundles set} for each grid axis whose bundles carry a label."""
    out = {}
    for axis, values in (campaign.get('grid') or {}).items():
        bundles = [v for v in values if isinstance(v, dict)] if isinstance(values, list) else []
        if any(LABEL in b for b in bundles):
            out[axis] = {k for b in bundles for k in b if k != LABEL}
    return out


def scenario_values(values: dict, labels) -> dict:
    """A point's scenario keys: its values less the labelled axes' names."""
    return {k: v for k, v in values.items() if k not in labels}


def points(campaign: dict) -> list[dict]:
    """The campaign's points, each {dotted key: value}: every grid combination, times `count`
    seeded draws of the random keys (the same draws on every machine)."""
    grid = campaign.get('grid') or {}
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ScenarioError(f'grid key {key}: give a non-empty list, got {values!r}')
    combos = [_combo(grid, vs) for vs in itertools.product(*grid.values())] or [{}]
    random = campaign.get('random')
    if not random:
        return combos
    count, keys = int(random.get('count', 1)), random.get('keys') or {}
    if count < 1 or not keys:
        raise ScenarioError('random: give count >= 1 and keys')
    overlap = set(keys) & {k for c in combos for k in c}
    if overlap:
        raise ScenarioError(f'keys both on the grid and drawn: {sorted(overlap)}')
    rng = np.random.default_rng(int(random.get('seed', 0)))
    return [{**c, **{k: _draw(rng, k, spec) for k, spec in keys.items()}}
            for c in combos for _ in range(count)]


def point_id(values: dict) -> str:
    """A stable id of a point's inputs (the resume key)."""
    text = json.dumps(values, sort_keys=True, default=float)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def base_scenario(campaign: dict, campaign_dir: Path) -> dict:
    """The base scenario's data, with the campaign's `set` applied."""
    if 'base' in campaign:
        path = Path(campaign['base'])
        scn = load(str(path if path.is_absolute() else campaign_dir / path))
    else:
        scn = from_dict(campaign.get('scenario') or {})
    if campaign.get('set'):
        scn = scn.with_changes(**campaign['set'])
    return scn.data


def run_point(base: dict, values: dict, labels=()) -> dict:
    """One point: the reference simulation of `base` with `values` set (but the `labels`,
    the labelled axes' names); its table row. Runs on a Dask worker (module-level, so it
    pickles by reference)."""
    from .metrics import run_summary
    from .sim import simulate
    scn = from_dict(base).with_changes(**scenario_values(values, labels))
    s = run_summary(simulate(scn))
    tr, st = s['tracking'], s['stability']
    return {'point': point_id(values), **values,
            'bounded': bool(st['bounded']),
            'diverged_at': st['diverged_at'] if st['diverged_at'] is not None else '',
            'rms_error_1': tr['rms_error'][0], 'rms_error_2': tr['rms_error'][1],
            'mean_abs_error': tr['mean_abs_error']}


def read_table(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline='') as f:
        return list(csv.DictReader(f))


def run_campaign(campaign: dict, campaign_dir: Path, out: Path, scheduler: str | None = None,
                 workers: int | None = None, progress=None) -> list[dict]:
    """Run the points not yet in out/results.csv on Dask; returns every row of the table."""
    from dask.distributed import Client, LocalCluster, as_completed
    base = base_scenario(campaign, campaign_dir)
    todo = points(campaign)
    labels = sorted(labelled_axes(campaign))
    for values in todo:  # a bad key or value fails here, with its point, before any worker
        try:
            from_dict(base).with_changes(**scenario_values(values, labels))
        except ScenarioError as exc:
            raise ScenarioError(f'point {values}: {exc}') from exc
    columns = ['point', *sorted({k for v in todo for k in v}), *METRICS]
    out.mkdir(parents=True, exist_ok=True)
    table = out / 'results.csv'
    existing = read_table(table)
    if existing and list(existing[0]) != columns:
        raise ScenarioError(f'{table} holds another campaign (columns differ): choose a new '
                            '--out')
    done = {row['point'] for row in existing}
    pending = [v for v in todo if point_id(v) not in done]
    if pending:
        cluster = None if scheduler else LocalCluster(
            n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
            dashboard_address=None)
        client = Client(scheduler or cluster)
        try:
            new = not table.exists()
            with open(table, 'a', newline='') as f:
                writer = csv.DictWriter(f, fieldnames=columns)
                if new:
                    writer.writeheader()
                futures = [client.submit(run_point, base, v, labels, pure=False)
                           for v in pending]
                for k, fut in enumerate(as_completed(futures), 1):
                    writer.writerow(fut.result())
                    f.flush()  # a row on disk as soon as its point is done: resumable
                    if progress is not None:
                        progress(len(done) + k, len(todo))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    rows = {row['point']: row for row in read_table(table)}
    ordered = [rows[point_id(v)] for v in todo if point_id(v) in rows]
    if len(ordered) == len(todo):
        tmp = table.with_suffix('.csv.tmp')
        with open(tmp, 'w', newline='') as f:
            writer = csv.DictWriter(f, fieldnames=columns)
            writer.writeheader()
            writer.writerows(ordered)
        tmp.replace(table)
    return ordered


def _numeric(rows: list[dict], key: str) -> np.ndarray | None:
    try:
        return np.array([float(r[key]) for r in rows])
    except (KeyError, ValueError):
        return None


def figures(rows: list[dict], campaign: dict, out: Path) -> list[Path]:
    """The stability map and the delay-margin curves, where the campaign's axes vary."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    written = []
    bounded = np.array([r['bounded'] == 'True' for r in rows])
    rms = np.array([math.hypot(float(r['rms_error_1']), float(r['rms_error_2'])) for r in rows])
    axes = campaign.get('map') or {}
    x, y = (_numeric(rows, axes[a]) if a in axes else None for a in ('x', 'y'))
    # one panel (and one delay-margin curve) per combination of the inputs that are not
    # numbers: the controller, the estimate source
    inputs = [k for k in (rows[0] if rows else {}) if k != 'point' and k not in METRICS]
    # a labelled bundle's keys are shown by its label
    hidden = set().union(*labelled_axes(campaign).values())
    labels = [k for k in inputs if k not in hidden and _numeric(rows, k) is None]

    def label(r):
        return ', '.join(r[k] for k in labels if r[k]) or 'base'
    kinds = sorted({label(r) for r in rows})
    if x is not None and y is not None:
        cols = min(3, len(kinds))
        nrows = math.ceil(len(kinds) / cols)
        fig, panels = plt.subplots(nrows, cols, figsize=(4.2 * cols, 3.4 * nrows),
                                   sharex=True, sharey=True, squeeze=False)
        norm = matplotlib.colors.LogNorm(vmin=max(rms[bounded].min(), 1e-6),
                                         vmax=rms[bounded].max()) if bounded.any() else None
        sc = None
        for ax, kind in zip(panels.flat, kinds):
            sel = np.array([label(r) == kind for r in rows])
            ok, bad = sel & bounded, sel & ~bounded
            if ok.any():
                sc = ax.scatter(x[ok], y[ok], c=rms[ok], cmap='viridis', norm=norm, s=24,
                                label='bounded')
            ax.scatter(x[bad], y[bad], marker='x', color='red', s=24, label='diverged')
            ax.set_title(kind, fontsize='medium')
        for ax in panels.flat[len(kinds):]:
            ax.set_visible(False)
        for ax in panels[-1]:
            ax.set_xlabel(axes['x'])
        for ax in panels[:, 0]:
            ax.set_ylabel(axes['y'])
        if sc is not None:
            fig.colorbar(sc, ax=panels, label='tracking RMS |e| [rad]')
        panels.flat[0].legend(loc='best', fontsize='small')
        fig.suptitle(f"{campaign.get('name', 'campaign')}: stability map (x: diverged)")
        written.append(out / 'stability_map.png')
        fig.savefig(written[-1], dpi=110, bbox_inches='tight')
        plt.close(fig)
    td = _numeric(rows, 'network.delay')
    if td is not None and len(set(td)) > 1:
        fig, ax = plt.subplots(figsize=(7, 5))
        for kind in kinds:
            sel = np.array([label(r) == kind for r in rows])
            order = np.argsort(td[sel])
            line, = ax.semilogy(td[sel][order], rms[sel][order], 'o-', ms=4, label=kind)
            bad = sel & ~bounded
            ax.semilogy(td[bad], rms[bad], 'x', color=line.get_color(), ms=9)
        ax.set_xlabel('network.delay td [s]')
        ax.set_ylabel('tracking RMS |e| [rad] (x: diverged)')
        ax.set_title('delay margin per controller')
        ax.legend(loc='best', fontsize='small')
        written.append(out / 'delay_margin.png')
        fig.savefig(written[-1], dpi=120, bbox_inches='tight')
        plt.close(fig)
    return written


def main(argv) -> int:
    ap = argparse.ArgumentParser(prog='ftc-sim campaign', description=__doc__.split('\n\n')[0])
    ap.add_argument('campaign', help='campaign YAML')
    ap.add_argument('--out', help='output directory (default results/campaign-<name>)')
    ap.add_argument('--scheduler', help='address of a running Dask scheduler (default: an '
                    'embedded LocalCluster)')
    ap.add_argument('--workers', type=int, help='LocalCluster worker processes (default: cores)')
    ap.add_argument('--quiet', action='store_true')
    args = ap.parse_args(argv)
    from .progress import Progress
    try:
        path = Path(args.campaign)
        try:
            campaign = yaml.safe_load(path.read_text()) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise ScenarioError(f'cannot read {path}: {exc}') from exc
        if not isinstance(campaign, dict):
            raise ScenarioError(f'{path}: a campaign is a mapping')
        out = Path(args.out or Path('results') / f"campaign-{campaign.get('name', path.stem)}")
        n = len(points(campaign))
        bar = None if args.quiet else Progress('ftc-sim campaign', n, 'points')
        rows = run_campaign(campaign, path.parent, out, args.scheduler, args.workers,
                            progress=None if bar is None else lambda k, total: bar.update_to(k))
        if bar is not None:
            bar.close(done=len(rows))
    except ScenarioError as exc:
        print(f'ftc-sim campaign: {exc}', file=sys.stderr)
        return 2
    (out / 'campaign.yaml').write_text(yaml.safe_dump(campaign, sort_keys=False))
    written = figures(rows, campaign, out)
    bounded = sum(r['bounded'] == 'True' for r in rows)
    print(f'{len(rows)} points ({bounded} bounded) in {out / "results.csv"}'
          + ''.join(f'\n  {p}' for p in written))
    return 0
