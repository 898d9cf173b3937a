"""ftc-sim campaign on Dask: the points a campaign names, each the reference simulation it
says, resumable, and the same table from an embedded LocalCluster and from a scheduler and a
worker started as separate processes."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ftc_analysis.campaign import point_id, points, read_table, run_campaign, run_point

CAMPAIGN = {
    'name': 'tiny',
    'set': {'duration': 1.5},
    'grid': {'network.delay': [0.1, 0.5], 'controller.type': ['pdsmc', 'pd_comp']},
    'random': {'count': 2, 'seed': 3,
               'keys': {'network.jitter': {'uniform': [0.0, 0.05]},
                        'plant.fault_scale': {'choice': [0.5, 1.0]}}},
    'map': {'x': 'network.delay', 'y': 'network.jitter'},
}


def test_points_are_the_grid_times_seeded_draws():
    p = points(CAMPAIGN)
    assert len(p) == 2 * 2 * 2
    assert {(v['network.delay'], v['controller.type']) for v in p} == {
        (0.1, 'pdsmc'), (0.1, 'pd_comp'), (0.5, 'pdsmc'), (0.5, 'pd_comp')}
    assert all(0.0 <= v['network.jitter'] <= 0.05 and v['plant.fault_scale'] in (0.5, 1.0)
               for v in p)
    assert points(CAMPAIGN) == p  # seeded: the same draws every time
    assert len({point_id(v) for v in p}) == len(p)


def test_a_grid_value_that_is_a_mapping_sets_its_keys_together():
    """Three controllers as bundles of keys, times two sources: six combinations, each
    point carrying its bundle's keys (and not the axis name), the random keys apart."""
    from ftc_analysis.campaign import figures
    from ftc_analysis.scenario import ScenarioError
    campaign = {'grid': {'controller': [
        {'controller.type': 'pdsmc', 'controller.delay_compensation': 'predictor'},
        {'controller.type': 'pd_comp', 'controller.delay_compensation': 'predictor'},
        {'controller.type': 'pdsmc', 'controller.delay_compensation': 'none'}],
        'fault_estimate': ['observer', 'oracle']},
        'random': {'count': 2, 'seed': 1, 'keys': {'network.delay': {'uniform': [0.1, 1.0]}}}}
    p = points(campaign)
    assert len(p) == 3 * 2 * 2 and all('controller' not in v for v in p)
    assert {(v['controller.type'], v['controller.delay_compensation'], v['fault_estimate'])
            for v in p} == {(t, c, s) for t, c in (('pdsmc', 'predictor'),
                                                   ('pd_comp', 'predictor'),
                                                   ('pdsmc', 'none'))
                            for s in ('observer', 'oracle')}
    with pytest.raises(ScenarioError, match='both on the grid and drawn'):
        points({**campaign, 'random': {'count': 1, 'keys': {
            'controller.type': {'choice': ['pdsmc']}}}})
    assert figures([], campaign, Path('.')) == []  # nothing to draw from no rows


def test_a_labelled_bundle_is_named_by_its_label(tmp_path):
    """A bundle's `label` is its axis's value in the table and the figures' panel names; it
    is not a scenario key, and the bundle's keys are set as without it."""
    from ftc_analysis.campaign import (base_scenario, figures, labelled_axes,
                                       scenario_values)
    from ftc_analysis.scenario import ScenarioError
    campaign = {'set': {'duration': 0.3}, 'grid': {
        'estimate': [{'label': 'true fault', 'fault_estimate': 'oracle'},
                     {'label': 'own, slow', 'fault_estimate': 'observer',
                      'observer.certified_alpha': 5.0, 'observer.certified_bandwidth': 20.0}],
        'network.delay': [0.0, 0.5]},
        'map': {'x': 'network.delay', 'y': 'network.delay'}}
    p = points(campaign)
    assert [v['estimate'] for v in p] == ['true fault'] * 2 + ['own, slow'] * 2
    assert labelled_axes(campaign) == {'estimate': {
        'fault_estimate', 'observer.certified_alpha', 'observer.certified_bandwidth'}}
    plain = scenario_values(p[3], ['estimate'])
    assert 'estimate' not in plain and plain['observer.certified_alpha'] == 5.0
    base = base_scenario(campaign, Path('.'))
    row = run_point(base, p[3], ['estimate'])
    assert row['estimate'] == 'own, slow'
    assert {k: v for k, v in row.items() if k not in ('estimate', 'point')} == {
        k: v for k, v in run_point(base, plain).items() if k != 'point'}
    with pytest.raises(ScenarioError, match='unknown key estimate'):
        run_point(base, p[3])  # the label is no scenario key
    rows = [{k: str(v) for k, v in run_point(base, v, ['estimate']).items()} for v in p]
    for r in rows:
        for k in ('observer.certified_alpha', 'observer.certified_bandwidth'):
            r.setdefault(k, '')
    import matplotlib.pyplot as plt
    titles = []
    real = plt.Axes.set_title
    try:
        plt.Axes.set_title = lambda ax, text, **kw: titles.append(text) or real(ax, text, **kw)
        figures(rows, campaign, tmp_path)
    finally:
        plt.Axes.set_title = real
    assert sorted(t for t in titles if 'delay margin' not in t) == ['own, slow', 'true fault']


@pytest.fixture(scope='module')
def local(tmp_path_factory):
    out = tmp_path_factory.mktemp('campaign') / 'local'
    calls = []
    rows = run_campaign(CAMPAIGN, Path('.'), out, workers=2,
                        progress=lambda k, n: calls.append(k))
    return out, rows, calls


def test_each_row_is_its_simulation(local):
    out, rows, calls = local
    expected = points(CAMPAIGN)
    assert [r['point'] for r in rows] == [point_id(v) for v in expected]  # campaign order
    assert len(calls) == len(expected)
    # a row is what the simulation of its point gives, run here
    from ftc_analysis.campaign import base_scenario
    direct = run_point(base_scenario(CAMPAIGN, Path('.')), expected[-1])
    assert {k: str(v) for k, v in direct.items()} == rows[-1]
    for r in rows:
        assert r['bounded'] in ('True', 'False')
        assert math.isfinite(float(r['rms_error_1'])) and float(r['rms_error_1']) > 0.0


def test_an_interrupted_campaign_resumes(local, tmp_path):
    out, rows, _ = local
    table = out / 'results.csv'
    again = tmp_path / 'resumed'
    again.mkdir()
    # as if it had stopped after five points
    lines = table.read_text().splitlines(keepends=True)
    (again / 'results.csv').write_text(''.join(lines[:6]))
    calls = []
    resumed = run_campaign(CAMPAIGN, Path('.'), again, workers=1,
                           progress=lambda k, n: calls.append(k))
    assert calls == [6, 7, 8]  # only the three missing points ran
    assert (again / 'results.csv').read_text() == table.read_text()
    assert resumed == rows


def test_a_scheduler_in_another_process_gives_the_same_table(local, tmp_path):
    out, rows, _ = local
    dask = str(Path(sys.executable).with_name('dask'))
    info = tmp_path / 'scheduler.json'
    env = dict(os.environ)
    procs = [subprocess.Popen([dask, 'scheduler', '--host', '127.0.0.1', '--port', '0',
                               '--no-dashboard', '--scheduler-file', str(info)], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60.0
        while not info.exists():
            assert time.monotonic() < deadline, 'the scheduler did not start'
            time.sleep(0.2)
        address = json.loads(info.read_text())['address']
        procs.append(subprocess.Popen(
            [dask, 'worker', address, '--nworkers', '1', '--nthreads', '1', '--no-dashboard'],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        remote = run_campaign(CAMPAIGN, Path('.'), tmp_path / 'remote', scheduler=address)
    finally:
        for p in reversed(procs):
            p.terminate()
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    assert remote == rows
    assert (tmp_path / 'remote' / 'results.csv').read_text() == (out / 'results.csv').read_text()


def test_the_cli_writes_the_table_and_the_maps(tmp_path):
    import yaml

    from ftc_analysis.cli import sim_main
    spec = tmp_path / 'tiny.yaml'
    spec.write_text(yaml.safe_dump(CAMPAIGN))
    out = tmp_path / 'cli'
    assert sim_main(['campaign', str(spec), '--out', str(out), '--workers', '1',
                     '--quiet']) == 0
    assert len(read_table(out / 'results.csv')) == 8
    for name in ('stability_map.png', 'delay_margin.png', 'campaign.yaml'):
        assert (out / name).stat().st_size > 0
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump({**CAMPAIGN, 'grid': {'network.delay': [0.0]}}))
    # jitter drawn up to 0.05 s on a 0 s delay: refused with the point, before any worker
    assert sim_main(['campaign', str(bad), '--out', str(tmp_path / 'bad')]) == 2
