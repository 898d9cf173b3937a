"""ftc-run: the experiments through the ROS graph, one scenario at a time.

    ftc-run [SCENARIO.yaml ...] [--out DIR] [--set key=value ...] [--no-report]

Without a scenario, the paper's set (share/ftc_bringup/scenarios/paper). For each scenario the
five nodes (plant, relay, observer, controller, recorder) are started as separate processes
from the install space, each with its own --params-file, in lockstep sim time; the plant stops
at the scenario's duration (or at its safety limit when the loop diverges), then the others
are stopped with SIGINT and the recorder closes the bag. Layout of DIR (default
results/<date-time>):

    DIR/<scenario>/scenario.yaml  params/<node>.yaml  logs/<node>.log  bag/  run.json
    DIR/metrics.json  DIR/report.md  DIR/figures/*.png      (ftc-report DIR)
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import yaml

from ftc_analysis.scenario import ScenarioError, load

from ftc_common.processes import node_executable, stop_process

from .system import NODES, node_parameters, params_file_text


def paper_scenarios() -> list[Path]:
    from ament_index_python.packages import get_package_share_directory
    return sorted(Path(get_package_share_directory('ftc_bringup'), 'scenarios', 'paper')
                  .glob('*.yaml'))


def _read_status(path: Path) -> dict | None:
    """The plant's run status (manip_plant.runtime.RunStatus), or None before it wrote one."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None  # not written yet, or caught mid-write: the next poll reads it


# set on Ctrl-C: every running scenario stops its graph and closes its bag
STOP = threading.Event()


def run_scenario(scn, out: Path, timeout: float | None = None, log=print,
                 mode: str = 'lockstep', domain_id: int | None = None) -> dict:
    """Run one scenario through the graph; returns what run.json holds. `domain_id`: the
    ROS_DOMAIN_ID of its processes (default: the environment's), so runs can overlap."""
    out.mkdir(parents=True, exist_ok=True)
    (out / 'params').mkdir(exist_ok=True)
    (out / 'logs').mkdir(exist_ok=True)
    bag = out / 'bag'
    if bag.exists():
        raise ScenarioError(f'{bag} exists; choose a new output directory')
    (out / 'scenario.yaml').write_text(yaml.safe_dump(scn.data, sort_keys=False))
    params = node_parameters(scn, str(bag), mode)
    status_file = out / 'plant_status.json'
    params['plant'].update({'progress_period': max(scn['duration'] / 10.0, 1.0),
                            'run_status_file': str(status_file)})
    env = dict(os.environ)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    procs: dict[str, subprocess.Popen] = {}
    logs = {}
    timeout = timeout or 120.0 + 5.0 * scn['duration']
    t0 = time.monotonic()
    # the plant last: it waits for its peers, which start listening in any order
    for package, exe, name in sorted(NODES, key=lambda n: n[2] == 'plant'):
        pfile = out / 'params' / f'{name}.yaml'
        pfile.write_text(params_file_text(name, params[name]))
        logs[name] = open(out / 'logs' / f'{name}.log', 'w')
        procs[name] = subprocess.Popen(
            [node_executable(package, exe), '--ros-args', '--params-file', str(pfile)],
            stdout=logs[name], stderr=subprocess.STDOUT, env=env)
    status = 'completed'
    last = -1.0
    try:
        while procs['plant'].poll() is None:
            time.sleep(0.5)
            for name, proc in procs.items():
                if name != 'plant' and proc.poll() is not None:
                    raise RuntimeError(f'{name} exited ({proc.returncode}) during the run; '
                                       f"see {out / 'logs' / (name + '.log')}")
            plant_status = _read_status(status_file)
            if plant_status and plant_status['plant_time_s'] != last:
                last = plant_status['plant_time_s']
                log(f'  {scn.name}: plant time {last:6.1f} / {scn["duration"]:g} s '
                    f'({time.monotonic() - t0:5.1f} s wall)')
            if STOP.is_set():
                status = 'interrupted'
                break
            if time.monotonic() - t0 > timeout:
                status = 'timeout'
                log(f'  {scn.name}: no end after {timeout:g} s wall: stopping the graph')
                break
        if procs['plant'].poll() not in (None, 0):
            status = f"plant exited {procs['plant'].returncode}"
    finally:
        wall = time.monotonic() - t0
        time.sleep(0.5)  # let the last messages reach the recorder
        order = ['plant', 'ftc_controller', 'fault_observer', 'relay', 'recorder']
        for name in order:
            stop_process(procs[name], 15.0)
        for f in logs.values():
            f.close()
    plant_status = _read_status(status_file) or {}
    state = plant_status.get('state')
    stopped = state == 'safety_stop'
    result = {
        'scenario': scn.name, 'mode': mode, 'status': 'safety stop' if stopped else status,
        'safety_stop': plant_status['reason'] if stopped else None,
        'plant_time_s': plant_status.get('plant_time_s') if state in (
            'completed', 'safety_stop') else None,
        'wall_time_s': wall, 'bag': str(bag),
        'return_codes': {n: p.returncode for n, p in procs.items()},
        'started': plant_status.get('steps', 0) > 0,
        'plant': plant_status,
    }
    if result['plant_time_s']:
        result['real_time_factor'] = result['plant_time_s'] / wall
    (out / 'run.json').write_text(json.dumps(result, indent=2))
    return result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='ftc-run', description=__doc__.split('\n\n')[0])
    ap.add_argument('scenarios', nargs='*', help='scenario files (default: the paper set)')
    ap.add_argument('--out', help='output directory (default results/<date-time>)')
    ap.add_argument('--set', action='append', metavar='KEY=VALUE',
                    help='change a scenario key in every scenario, e.g. network.delay=0.2')
    ap.add_argument('--timeout', type=float, help='wall seconds per scenario before stopping')
    ap.add_argument('--jobs', type=int, default=1,
                    help='scenarios run at once, each graph on its own ROS_DOMAIN_ID (lockstep '
                    'results do not depend on it; 2 suits a 2-core machine)')
    ap.add_argument('--no-report', action='store_true', help='skip ftc-report at the end')
    ap.add_argument('--wall-clock', action='store_true',
                    help='run on the wall clock instead of lockstep sim time (results then '
                    'depend on the machine; for measuring what the graph holds)')
    args = ap.parse_args(argv)
    from ftc_analysis.cli import _parse_set
    try:
        files = [Path(s) for s in args.scenarios] or paper_scenarios()
        scenarios = [load(str(f)) for f in files]
        if args.set:
            changes = _parse_set(args.set)
            scenarios = [s.with_changes(**changes) for s in scenarios]
        for s in scenarios:
            # refuse what the graph cannot run before starting anything
            node_parameters(s, 'check', 'wall' if args.wall_clock else 'lockstep')
        names = [s.name for s in scenarios]
        if len(set(names)) != len(names):
            raise ScenarioError(f'scenario names must differ: {names}')
    except ScenarioError as exc:
        print(f'ftc-run: {exc}', file=sys.stderr)
        return 2
    out = Path(args.out or Path('results') / time.strftime('%Y%m%d-%H%M%S'))
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    base_domain = int(os.environ.get('ROS_DOMAIN_ID', '0'))
    jobs = max(1, min(args.jobs, len(scenarios)))

    def one(i: int) -> dict:
        scn = scenarios[i]
        print(f'[{i + 1}/{len(scenarios)}] {scn.name}: {scn["duration"]:g} s of plant time',
              flush=True)
        if STOP.is_set():
            raise RuntimeError('stopped')
        r = run_scenario(scn, out / scn.name, args.timeout, log=lambda m: print(m, flush=True),
                         mode='wall' if args.wall_clock else 'lockstep',
                         domain_id=None if jobs == 1 else (base_domain + i % jobs) % 101)
        rtf = r.get('real_time_factor')
        print(f"  {scn.name}: {r['status']}, {r['wall_time_s']:.1f} s wall"
              + (f', real-time factor {rtf:.2f}' if rtf else '')
              + (f"; {r['safety_stop']}" if r['safety_stop'] else ''), flush=True)
        return r

    from concurrent.futures import ThreadPoolExecutor
    try:
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            # job k always takes scenarios k, k + jobs, ...: one graph per domain at a time
            lanes = [pool.submit(lambda k=k: [one(i) for i in range(k, len(scenarios), jobs)])
                     for k in range(jobs)]
            try:
                for lane in lanes:
                    lane.result()  # re-raises what failed in a lane
            except KeyboardInterrupt:
                STOP.set()
                print('ftc-run: interrupted; stopping the graphs', file=sys.stderr, flush=True)
                for lane in lanes:
                    lane.exception()
                return 130
    except (ScenarioError, RuntimeError) as exc:
        STOP.set()
        print(f'ftc-run: {exc}', file=sys.stderr)
        return 1
    print(f'all runs: {time.monotonic() - t0:.1f} s wall -> {out}', flush=True)
    if args.no_report:
        return 0
    from ftc_analysis.report import main as report_main
    return report_main([str(out)])


if __name__ == '__main__':
    raise SystemExit(main())
