"""ftc-run: the experiments through the ROS graph, one scenario at a time.

    ftc-run [SCENARIO.yaml ...] [--out DIR] [--set key=value ...] [--no-report]
            [--wall-clock [--respawn] [--nice N]] [--live [PORT]]
            [--hosts NODE=HOST,... [--print-commands [--static-peers]]]

Without a scenario, the paper's set (share/ftc_bringup/scenarios/paper). For each scenario the
five nodes (plant, relay, observer, controller, recorder) are started as separate processes
from the install space, each with its own --params-file, in lockstep sim time; the plant stops
at the scenario's duration (or at its safety limit when the loop diverges), then the others
are stopped with SIGINT and the recorder closes the bag. With --respawn (wall clock), a node
that dies is started again with its parameters, as a launch file's `respawn=True` does (a
respawned recorder writes bag.<n>/; a respawned plant starts its arm over, with a new time
origin that the others follow). With --live, the live view (ftc_bringup.live_view) serves
each running graph to Foxglove on ws://localhost:PORT (default 8765; lane k of --jobs on
PORT + k).

With --hosts (ftc_bringup.hosts), nodes run on other hosts and the graph talks Fast DDS over
UDP/IP (SUBNET discovery) instead of the loopback: a HOST that is a network namespace of this
machine (`ip netns list`) runs its nodes under `ip netns exec HOST`; unplaced nodes run here.
A real machine cannot be started from here: --print-commands writes the params files as a run
would and prints, per host, the shell lines that start each node there (ssh for a real
machine, the same checkout at the same path; ROS_STATIC_PEERS with --static-peers, where
multicast is blocked), then exits without starting anything. Layout of DIR (default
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

from ftc_analysis.progress import Progress, write_line
from ftc_analysis.scenario import ScenarioError, load

from ftc_common.processes import node_executable, set_nice, stop_processes

from . import hosts as hostlib
from .system import (CONTROL_PATH_NICE, LIVE_VIEW, NODES, control_path, node_parameters,
                     params_file_text)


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
# stopped stage by stage, each stage's nodes side by side: the plant first (no sample is
# made after it), the recorder last (it takes what the others published before they went).
# The observer reads what its input holds before it goes (ftc_common.spin.drain): off the
# control path (an oracle run) it may lag the plant's end
STOP_STAGES = (('live_view', 'plant'), ('ftc_controller', 'fault_observer', 'relay'),
               ('recorder',))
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
    one by one (the fault-injection tests do); `stop()` stops them all as a run ends.
    `hosts`: {node: host} (ftc_bringup.hosts; unplaced nodes here), where a host is this
    machine or one of its network namespaces (ValueError for any other: nothing can be
    started on a real machine from here). `nice`: {node: nice value} set on each as it starts
    (a refusal is logged once and the rest start at the default priority)."""

    def __init__(self, out: Path, params: dict[str, dict], env: dict | None = None,
                 hosts: dict[str, str] | None = None, nice: dict[str, int] | None = None,
                 log=print) -> None:
        self.out, self.params = out, params
        self.nice = dict(nice or {})
        self._log = log
        self.hosts = dict(hosts or {})
        kinds = hostlib.classify(self.hosts, hostlib.list_namespaces() if self.hosts else ())
        self._prefix = {n: kinds.prefix(hostlib.host_of(self.hosts, n)) for n in params}
        self.env = hostlib.multihost_env(graph_env(env), self.hosts, params)
        (out / 'params').mkdir(parents=True, exist_ok=True)
        (out / 'logs').mkdir(exist_ok=True)
        self.procs: dict[str, subprocess.Popen] = {}
        self.restarts = dict.fromkeys(self.params, 0)
        self.bags = [params['recorder']['output']]
        self._logs = {}
        self._pumps: dict[str, threading.Thread] = {}
        self._exe = {name: (package, exe) for package, exe, name in NODES + (LIVE_VIEW,)}

    def start(self, name: str) -> None:
        params = self.params[name]
        if name == 'recorder' and self.restarts[name]:
            params = {**params, 'output': f"{self.bags[0]}.{self.restarts[name]}"}
            self.bags.append(params['output'])
        pfile = self.out / 'params' / f'{name}.yaml'
        pfile.write_text(params_file_text(name, params))
        if name not in self._logs:
            self._logs[name] = open(self.out / 'logs' / f'{name}.log', 'ab')
        log = self._logs[name]
        if self.restarts[name]:
            self._pumps[name].join()  # what the dead one wrote, before the restart line
            log.write(f'\n[ftc-run] restart {self.restarts[name]} of {name}\n'.encode())
            log.flush()
        # `ip netns exec` execs the node in place: its pid is the node's, signals reach it
        self.procs[name] = subprocess.Popen(
            [*self._prefix[name], node_executable(*self._exe[name]), '--ros-args',
             '--params-file', str(pfile)],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=self.env)
        self._pumps[name] = _pump(self.procs[name].stdout, log, name)
        if self.nice.get(name):
            self._set_nice(name)

    def _set_nice(self, name: str) -> None:
        reason = set_nice(self.procs[name].pid, self.nice[name])
        if reason is not None:  # not root: run without it
            self._log(f'  {name}: cannot set nice {self.nice[name]} ({reason}); '
                      'running at the default priority')
            self.nice = {}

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
        for stage in STOP_STAGES:
            stop_processes([self.procs[n] for n in stage if n in self.procs], timeout)
        for pump in self._pumps.values():
            pump.join(timeout)
        for f in self._logs.values():
            f.close()
        return {n: p.returncode for n, p in self.procs.items()}


def _pump(pipe, log, name: str) -> threading.Thread:
    """A thread that copies a node's output pipe to its log file as it comes, until the node
    ends. The node writes to a pipe, never to the file: appending to a file waits for the
    filesystem's journal, which on a loaded disk held a node's one thread for seconds; a pipe
    holds 64 KiB, minutes of a node's log, while this thread waits instead."""
    def copy() -> None:
        with pipe:
            for chunk in iter(lambda: os.read(pipe.fileno(), 65536), b''):
                log.write(chunk)
                log.flush()
    thread = threading.Thread(target=copy, name=f'log {name}', daemon=True)
    thread.start()
    return thread


def _run_parameters(scn, out: Path, mode: str, live_port: int | None) -> dict[str, dict]:
    """The node parameters of a run of `scn` into `out` (scenario.yaml written there)."""
    out.mkdir(parents=True, exist_ok=True)
    bag = out / 'bag'
    if bag.exists():
        raise ScenarioError(f'{bag} exists; choose a new output directory')
    (out / 'scenario.yaml').write_text(yaml.safe_dump(scn.data, sort_keys=False))
    params = node_parameters(scn, str(bag), mode, live_port)
    params['plant'].update({'progress_period': max(scn['duration'] / 10.0, 1.0),
                            'run_status_file': str(out / 'plant_status.json')})
    return params


def run_scenario(scn, out: Path, timeout: float | None = None, log=print,
                 mode: str = 'lockstep', domain_id: int | None = None,
                 respawn: bool = False, live_port: int | None = None,
                 progress=None, hosts: dict[str, str] | None = None,
                 nice: int = 0) -> dict:
    """Run one scenario through the graph; returns what run.json holds. `domain_id`: the
    ROS_DOMAIN_ID of its processes (default: the environment's), so runs can overlap.
    `respawn`: start a node that dies again (wall clock only: a lockstep run with a restarted
    node would not be the function of its scenario that lockstep promises). `live_port`: serve
    the graph to Foxglove there (ftc_bringup.live_view). `progress(label, total)`: makes an
    ftc_analysis.progress.Progress-like object that gets the plant time [s] of `total` as the
    run goes and its final status at the end; None: a `log` line per new plant time.
    `hosts`: {node: host} (see Graph; None: every node here, as without --hosts). `nice`: the
    nice value of the nodes on the control path (system.control_path), wall clock only (0:
    none; lockstep results do not depend on scheduling)."""
    if respawn and mode == 'lockstep':
        raise ScenarioError('--respawn needs --wall-clock (lockstep results would depend on '
                            'when a node died)')
    params = _run_parameters(scn, out, mode, live_port)
    bag = out / 'bag'
    status_file = out / 'plant_status.json'
    env = dict(os.environ)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    graph = Graph(out, params, env, hosts, log=log, nice=dict.fromkeys(
        control_path(scn), nice) if mode == 'wall' else None)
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
            time.sleep(0.1)  # the plant's end is seen within this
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


def _checkout_root() -> str:
    """This checkout (FTC_ROOT of scripts/env.sh, else above the install space)."""
    if os.environ.get('FTC_ROOT'):
        return os.environ['FTC_ROOT']
    exe = node_executable('manip_plant', 'plant_node')
    return exe.split(f'{os.sep}ros_ws{os.sep}install{os.sep}')[0]


def print_commands(scenarios, out: Path, mode: str, live_port: int | None,
                   placement: dict[str, str], kinds: hostlib.HostKinds,
                   static_peers: bool = False, stream=None) -> None:
    """Write each scenario's params files under `out` (absolute paths in them, as every host
    reads them at the same path) and print the lines that run it on its hosts by hand (to
    `stream`, default the sys.stdout of the call)."""
    stream = stream or sys.stdout
    out = out.resolve()
    root = _checkout_root()
    exe = {name: (package, executable) for package, executable, name in NODES + (LIVE_VIEW,)}
    for scn in scenarios:
        d = out / scn.name
        params = _run_parameters(scn, d, mode, live_port)
        env = hostlib.multihost_env(graph_env(), placement, params)
        (d / 'params').mkdir(exist_ok=True)
        commands = []
        for name, values in params.items():
            pfile = d / 'params' / f'{name}.yaml'
            pfile.write_text(params_file_text(name, values))
            commands.append(hostlib.NodeCommand(
                name, hostlib.host_of(placement, name),
                (node_executable(*exe[name]), '--ros-args', '--params-file', str(pfile))))
        print(f'# {scn.name} ({mode}, {scn["duration"]:g} s of plant time): one line per '
              'node, each in a terminal of its own (or ended with &), the plant last: it '
              'starts once the others have joined; Ctrl-C stops a node cleanly', file=stream)
        for line in hostlib.shell_commands(commands, env, kinds, root, static_peers):
            print(line, file=stream)
        recorder_host = hostlib.host_of(placement, 'recorder')
        fetch = (f'scp -r {recorder_host}:{d / "bag"} {d}/ && '
                 if recorder_host in kinds.remote else '')
        print(f'# then: {fetch}ftc-report {out}', file=stream)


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
    ap.add_argument('--nice', type=int, default=CONTROL_PATH_NICE, metavar='N',
                    help='with --wall-clock: the nice value of the nodes a command waits for '
                    '(plant, relay, controller, and the observer when its estimate is '
                    f'compensated), so that they take a core before the recorder (default '
                    f'{CONTROL_PATH_NICE}; needs root or CAP_SYS_NICE below 0; 0: none)')
    ap.add_argument('--respawn', action='store_true',
                    help='start a node that dies again (with --wall-clock), like a launch '
                    "file's respawn=True")
    ap.add_argument('--live', nargs='?', type=int, const=8765, metavar='PORT',
                    help='serve each running graph to Foxglove (ftc_bringup.live_view) on '
                    'ws://localhost:PORT (default 8765; lane k of --jobs on PORT + k)')
    ap.add_argument('--hosts', metavar='NODE=HOST,...',
                    help=f"run nodes elsewhere (nodes: {', '.join(hostlib.PLACEABLE)}; "
                    'unplaced: here): a HOST that is a '
                    'network namespace here runs its nodes under `ip netns exec HOST`; any '
                    'other is a real machine, for --print-commands')
    ap.add_argument('--print-commands', action='store_true',
                    help='write the params files and print the shell lines that start each '
                    'node on its host (ssh for a real machine), without starting anything')
    ap.add_argument('--static-peers', action='store_true',
                    help='with --print-commands on real machines: give each host the others '
                    'in ROS_STATIC_PEERS (for networks that block multicast)')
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
        nodes = [n for _, _, n in NODES] + ([LIVE_VIEW[2]] if args.live is not None else [])
        placement = hostlib.parse_placement(args.hosts or '')
        if 'live_view' in placement and args.live is None:
            raise ScenarioError('--hosts: live_view is placed, but runs only with --live')
        if (args.print_commands or args.static_peers) and not args.hosts:
            raise ScenarioError('--print-commands and --static-peers go with --hosts')
        if args.static_peers and not args.print_commands:
            raise ScenarioError('--static-peers goes with --print-commands (real machines)')
        kinds = hostlib.classify(placement, hostlib.list_namespaces() if placement else ())
        if kinds.remote and not args.print_commands:
            raise ScenarioError(
                f"--hosts: {', '.join(sorted(kinds.remote))}: not a network namespace here, "
                'and ftc-run cannot start nodes on another machine: use --print-commands')
    except (ScenarioError, ValueError) as exc:
        print(f'ftc-run: {exc}', file=sys.stderr)
        return 2
    out = Path(args.out or Path('results') / time.strftime('%Y%m%d-%H%M%S'))
    mode = 'wall' if args.wall_clock else 'lockstep'
    if args.print_commands:
        try:
            print_commands(scenarios, out, mode, args.live, placement, kinds,
                           args.static_peers)
        except (ScenarioError, ValueError) as exc:
            print(f'ftc-run: {exc}', file=sys.stderr)
            return 2
        return 0
    here = [n for n in nodes if hostlib.host_of(placement, n) == hostlib.LOCAL]
    if kinds.namespaces and here:
        # nothing routes between this machine's own network and a namespace's by default
        print(f"ftc-run: warning: {', '.join(here)} run here, outside the namespaces "
              f"{', '.join(sorted(kinds.namespaces))}: they reach each other only if you "
              'routed between them', file=sys.stderr)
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
                         mode=mode,
                         domain_id=None if jobs == 1 else (base_domain + i % jobs) % 101,
                         respawn=args.respawn,
                         live_port=None if args.live is None else args.live + i % jobs,
                         # lane k keeps row k of the terminal; indented like the lines above
                         progress=lambda label, total: Progress(
                             f'  {label}', total, 's', position=i % jobs, stream=sys.stdout),
                         hosts=placement or None, nice=args.nice)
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
