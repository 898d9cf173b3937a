"""ftc-run: the experiments through the ROS graph, one scenario at a time.

    ftc-run [SCENARIO.yaml ...] [--out DIR] [--set key=value ...] [--no-report]
            [--wall-clock [--respawn]] [--live [PORT]]

Without a scenario, the paper's set (share/ftc_bringup/scenarios/paper). For each scenario the
five nodes (plant, relay, observer, controller, recorder) are started as separate processes
from the install space, each with its own --params-file, in lockstep sim time; the plant stops
at the scenario's duration (or at its safety limit when the loop diverges), then the others
are stopped with SIGINT and the recorder closes the bag. With --respawn (wall clock), a node
that dies is started again with its parameters, as a launch file's `respawn=True` does (a
respawned recorder writes bag.<n>/; a respawned plant starts its arm over, with a new time
origin that the others follow). With --live, the live view (ftc_bringup.live_view) serves
each running graph to Foxglove on ws://localhost:PORT (default 8765; lane k of --jobs on
PORT + k). Layout of DIR (default results/<date-time>):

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

from ftc_analysis.progress import Progress, write_line
from ftc_analysis.scenario import ScenarioError, load

from ftc_common.processes import node_executable, stop_process

from .system import LIVE_VIEW, NODES, node_parameters, params_file_text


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
STOP_ORDER = ('live_view', 'plant', 'ftc_controller', 'fault_observer', 'relay', 'recorder')
FINAL_STATES = ('completed', 'safety_stop', 'interrupted')


def graph_env(env: dict | None = None) -> dict:
    """The environment of a graph's processes: `env` (default os.environ) with the DDS set-up
    that survives a killed node, unless FTC_DDS_PROFILE=none:
    - UDP only (FASTDDS_BUILTIN_TRANSPORTS=UDPv4 with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET):
      under LOCALHOST rmw_fastrtps adds the shared-memory transport whatever is asked, and a
      SIGKILLed node leaves its shared-memory ports behind: a node restarted in its place then
      received nothing for 2-11 s here. The graph keeps to itself by its ROS_DOMAIN_ID;
    - the discovery timings of share/ftc_bringup/config/fastdds.xml (a restarted node is found
      at once; a dead one forgotten within 5 s), unless FASTRTPS_DEFAULT_PROFILES_FILE is set.
    """
    env = dict(os.environ if env is None else env)
    if env.get('FTC_DDS_PROFILE', '') == 'none':
        return env
    from ament_index_python.packages import get_package_share_directory
    env.update({'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'})
    env.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', os.path.join(
        get_package_share_directory('ftc_bringup'), 'config', 'fastdds.xml'))
    return env


class Graph:
    """The five node processes of one run, each from its --params-file under out/params,
    logging to out/logs/<node>.log (appended across restarts). Start, kill and restart them
    one by one (the fault-injection tests do); `stop()` stops them all as a run ends."""

    def __init__(self, out: Path, params: dict[str, dict], env: dict | None = None) -> None:
        self.out, self.params, self.env = out, params, graph_env(env)
        (out / 'params').mkdir(parents=True, exist_ok=True)
        (out / 'logs').mkdir(exist_ok=True)
        self.procs: dict[str, subprocess.Popen] = {}
        self.restarts = dict.fromkeys(self.params, 0)
        self.bags = [params['recorder']['output']]
        self._logs = {}
        self._exe = {name: (package, exe) for package, exe, name in NODES + (LIVE_VIEW,)}

    def start(self, name: str) -> None:
        params = self.params[name]
        if name == 'recorder' and self.restarts[name]:
            params = {**params, 'output': f"{self.bags[0]}.{self.restarts[name]}"}
            self.bags.append(params['output'])
        pfile = self.out / 'params' / f'{name}.yaml'
        pfile.write_text(params_file_text(name, params))
        if name not in self._logs:
            self._logs[name] = open(self.out / 'logs' / f'{name}.log', 'a')
        log = self._logs[name]
        if self.restarts[name]:
            log.write(f'\n[ftc-run] restart {self.restarts[name]} of {name}\n')
            log.flush()
        self.procs[name] = subprocess.Popen(
            [node_executable(*self._exe[name]), '--ros-args', '--params-file', str(pfile)],
            stdout=log, stderr=subprocess.STDOUT, env=self.env)

    def start_all(self) -> None:
        # the plant last: it waits for its peers, which start listening in any order
        for name in sorted(self.params, key=lambda n: n == 'plant'):
            self.start(name)

    def kill(self, name: str, sig: int = 9) -> None:
        """Send `sig` (default SIGKILL) to a node and wait for it to die."""
        self.procs[name].send_signal(sig)
        self.procs[name].wait()

    def restart(self, name: str) -> None:
        self.restarts[name] += 1
        self.start(name)

    def dead(self) -> list[str]:
        return [n for n, p in self.procs.items() if p.poll() is not None]

    def stop(self, timeout: float = 15.0) -> dict[str, int]:
        for name in STOP_ORDER:
            if name in self.procs:
                stop_process(self.procs[name], timeout)
        for f in self._logs.values():
            f.close()
        return {n: p.returncode for n, p in self.procs.items()}


def run_scenario(scn, out: Path, timeout: float | None = None, log=print,
                 mode: str = 'lockstep', domain_id: int | None = None,
                 respawn: bool = False, live_port: int | None = None,
                 progress=None) -> dict:
    """Run one scenario through the graph; returns what run.json holds. `domain_id`: the
    ROS_DOMAIN_ID of its processes (default: the environment's), so runs can overlap.
    `respawn`: start a node that dies again (wall clock only: a lockstep run with a restarted
    node would not be the function of its scenario that lockstep promises). `live_port`: serve
    the graph to Foxglove there (ftc_bringup.live_view). `progress(label, total)`: makes an
    ftc_analysis.progress.Progress-like object that gets the plant time [s] of `total` as the
    run goes and its final status at the end; None: a `log` line per new plant time."""
    if respawn and mode == 'lockstep':
        raise ScenarioError('--respawn needs --wall-clock (lockstep results would depend on '
                            'when a node died)')
    out.mkdir(parents=True, exist_ok=True)
    bag = out / 'bag'
    if bag.exists():
        raise ScenarioError(f'{bag} exists; choose a new output directory')
    (out / 'scenario.yaml').write_text(yaml.safe_dump(scn.data, sort_keys=False))
    params = node_parameters(scn, str(bag), mode, live_port)
    status_file = out / 'plant_status.json'
    params['plant'].update({'progress_period': max(scn['duration'] / 10.0, 1.0),
                            'run_status_file': str(status_file)})
    env = dict(os.environ)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    graph = Graph(out, params, env)
    procs = graph.procs
    timeout = timeout or 120.0 + 5.0 * scn['duration']
    t0 = time.monotonic()
    graph.start_all()
    if live_port is not None:
        log(f'  {scn.name}: live view on ws://localhost:{live_port} (Foxglove: Open connection)')
    status = 'completed'
    last = -1.0
    bar = None if progress is None else progress(scn.name, float(scn['duration']))
    try:
        while True:
            time.sleep(0.5)
            for name in graph.dead():
                if name == 'plant' and (_read_status(status_file) or {}).get(
                        'state') in FINAL_STATES:
                    continue  # the run's end
                if not respawn:
                    if name == 'plant':
                        continue  # reported below from its exit status
                    raise RuntimeError(f'{name} exited ({procs[name].returncode}) during the '
                                       f"run; see {out / 'logs' / (name + '.log')}")
                log(f'  {scn.name}: {name} died ({procs[name].returncode}); respawning')
                graph.restart(name)
            if procs['plant'].poll() is not None:
                break
            plant_status = _read_status(status_file)
            if bar is not None and plant_status:
                # the plant's state only when it says more than that it runs
                note = ', '.join(
                    ([plant_status['state']] if plant_status['state'] != 'running' else [])
                    + [f'{name} restarted {k}x' for name, k in graph.restarts.items() if k])
                bar.update_to(float(plant_status['plant_time_s']), note)
            elif plant_status and plant_status['plant_time_s'] != last:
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
    except BaseException as exc:
        if bar is not None:
            bar.close(f'failed: {type(exc).__name__}')
        raise
    finally:
        wall = time.monotonic() - t0
        time.sleep(0.5)  # let the last messages reach the recorder
        graph.stop()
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
        'restarts': {n: k for n, k in graph.restarts.items() if k}, 'bags': graph.bags,
        'started': plant_status.get('steps', 0) > 0,
        'plant': plant_status,
    }
    if result['plant_time_s']:
        result['real_time_factor'] = result['plant_time_s'] / wall
    (out / 'run.json').write_text(json.dumps(result, indent=2))
    if bar is not None:
        # the plant's own last word on its time: the loop may stop before it reads it
        final_time = plant_status.get('plant_time_s')
        bar.close(result['status'], done=None if final_time is None else float(final_time))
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
    ap.add_argument('--respawn', action='store_true',
                    help='start a node that dies again (with --wall-clock), like a launch '
                    "file's respawn=True")
    ap.add_argument('--live', nargs='?', type=int, const=8765, metavar='PORT',
                    help='serve each running graph to Foxglove (ftc_bringup.live_view) on '
                    'ws://localhost:PORT (default 8765; lane k of --jobs on PORT + k)')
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
        if args.respawn and not args.wall_clock:
            raise ScenarioError('--respawn needs --wall-clock (lockstep results would depend '
                                'on when a node died)')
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
        # write_line: whole lines from the lanes, above the bars on a terminal
        write_line(f'[{i + 1}/{len(scenarios)}] {scn.name}: {scn["duration"]:g} s of plant '
                   'time', sys.stdout)
        if STOP.is_set():
            raise RuntimeError('stopped')
        r = run_scenario(scn, out / scn.name, args.timeout,
                         log=lambda m: write_line(m, sys.stdout),
                         mode='wall' if args.wall_clock else 'lockstep',
                         domain_id=None if jobs == 1 else (base_domain + i % jobs) % 101,
                         respawn=args.respawn,
                         live_port=None if args.live is None else args.live + i % jobs,
                         # lane k keeps row k of the terminal; indented like the lines above
                         progress=lambda label, total: Progress(
                             f'  {label}', total, 's', position=i % jobs, stream=sys.stdout))
        rtf = r.get('real_time_factor')
        write_line(f"  {scn.name}: {r['status']}, {r['wall_time_s']:.1f} s wall"
                   + (f', real-time factor {rtf:.2f}' if rtf else '')
                   + (f"; {r['safety_stop']}" if r['safety_stop'] else ''), sys.stdout)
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
