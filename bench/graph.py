"""What the whole graph holds on the wall clock: plant, relay, observer, controller and recorder
(five rclpy processes) at several sample/control rates, against the reference simulation.

    python bench/graph.py [--seconds 30] [--rates 1000,500,200,100] [--modes grid,timed]
                          [--fault-case 3] [--nice N]

For each rate and mode: one `ftc-run --wall-clock` run of fault case 3 (ramp from 5 s; or
--fault-case), PDSMC with the predictor at td = 0.5 s compensating with the true fault; from
its bag: the rates achieved,
the plant -> recorder hop latency, the relay's delay error, the controller's tick jitter, and
the tracking RMS beside the reference simulation's (what lockstep reproduces exactly), and
which commands acted at the instant the controller predicted for them
(ftc_analysis.command_timing). Modes: 'grid', the plant takes each command at the first command
instant after it arrives; 'timed' (scenario plant.timed_commands), at the instant its tick
predicted (ftc_common.command_grid).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from ftc_analysis.bagdata import cpu_shares, read_run
from ftc_analysis.command_timing import command_timing
from ftc_analysis.metrics import tracking_metrics
from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate
from ftc_controller.params import SPEC as CONTROLLER_SPEC
from ftc_controller.runtime import ControllerRuntime
from manip_model import SinusoidalTrajectory


def scenario(rate: float, seconds: float, mode: str = 'grid', fault_case: int = 3) -> dict:
    return {'name': f'wall_{int(rate)}hz_{mode}', 'duration': seconds,
            'rates': {'physics': 1000.0, 'publish': rate, 'control': rate},
            'plant': {'fault_case': fault_case, 'fault_time_shift': -15.0,
                      'timed_commands': mode == 'timed'},
            'network': {'delay': 0.5},
            'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
            'fault_estimate': 'oracle'}


def ms(v) -> str:
    v = np.asarray(v) * 1e3
    return f'{np.median(v):7.2f} {np.percentile(v, 99):7.2f} {np.max(v):8.2f}'


def instants_answered(stamps: np.ndarray, act_time, rate: float, t0: float,
                      t1: float) -> float:
    """The share of the command instants in [t0, t1) for which a command was computed: each
    command's instant is its tick's act_time (the instant the controller predicted to, and with
    timed commands the one the plant applies it at; a timed tick's stamp can be the next
    period's). Two commands for one instant count once; this is the plant's view of the ticks
    the controller answered."""
    acts = np.array([act_time(t) for t in stamps])
    k = np.floor(acts * rate + 1e-6).astype(int)
    k0, k1 = int(np.ceil(t0 * rate)), int(np.floor(t1 * rate))
    return len(np.unique(k[(k >= k0) & (k < k1)])) / max(k1 - k0, 1)


def bare_timer_share(rate: float, seconds: float = 5.0) -> float:
    """CPU share of an rclpy node whose timer at `rate` does nothing (bench/_bare_timer.py),
    the floor of any node woken at that rate."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    subprocess.run([sys.executable, str(Path(__file__).with_name('_bare_timer.py')),
                    str(seconds), str(rate)], capture_output=True, check=True)
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu / wall  # (includes its start-up: an upper bound)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('--seconds', type=float, default=30.0)
    ap.add_argument('--rates', default='1000,500,200,100')
    ap.add_argument('--modes', default='grid,timed')
    ap.add_argument('--fault-case', type=int, default=3, choices=(0, 1, 2, 3))
    ap.add_argument('--nice', type=int, help="ftc-run's --nice (default: ftc-run's)")
    args = ap.parse_args()
    rates = [float(r) for r in args.rates.split(',')]
    modes = args.modes.split(',')
    work = Path(tempfile.mkdtemp(prefix='bench_graph_'))
    print(f'bench/graph.py: {args.seconds:g} s wall per rate, td = 0.5 s, executor '
          f"{os.environ.get('FTC_EXECUTOR', 'events')}, 2 cores")
    print('  rate   states/s  cmds/s | hop plant->rec [ms]   | relay |err| [ms]      | '
          'tick period err [ms]  | RMS q1/q2 wall   | RMS q1/q2 reference')
    print('  [Hz]                   | median   p99     max  | median   p99     max  | '
          'median   p99     max  |')
    rows = []
    for rate, mode in [(r, m) for r in rates for m in modes]:
        scn = scenario(rate, args.seconds, mode, args.fault_case)
        f = work / f"{scn['name']}.yaml"
        f.write_text(yaml.safe_dump(scn))
        nice = [] if args.nice is None else ['--nice', str(args.nice)]
        r = subprocess.run(['ftc-run', str(f), '--wall-clock', '--no-report', *nice, '--out',
                            str(work / scn['name'])], capture_output=True, text=True)
        if r.returncode != 0:
            print(f'  {rate:5.0f}  run failed: {r.stderr.strip()[-300:]}')
            continue
        data = read_run(work / scn['name'] / scn['name'] / 'bag')
        js, dl = data.get('/joint_states'), data.get('/joint_states_delayed')
        cmd = data.get('/ftc_controller/command_stamped')
        span = js.stamp[-1] - js.stamp[0]
        acted = cmd.stamp[np.isfinite(cmd.effort[:, 0])]
        hop = js.log - js.stamp
        relay = np.abs(dl.log - dl.stamp - 0.5)
        tick = np.abs(np.diff(cmd.stamp) - 1.0 / rate)
        traj = SinusoidalTrajectory()
        q_des = np.array([traj.sample(t)[0] for t in js.stamp])
        late = js.stamp > 5.0
        wall = tracking_metrics(js.stamp[late], js.position[late, :2], q_des[late])['rms_error']
        sim = simulate(from_dict(scn))
        late_s = sim.t > 5.0
        ref = tracking_metrics(sim.t[late_s], sim.q[late_s], sim.q_des[late_s])['rms_error']
        # the controller's own act_time, from the parameters the run gave it
        ran = yaml.safe_load((work / scn['name'] / scn['name'] / 'params' /
                              'ftc_controller.yaml').read_text())
        ran = ran['ftc_controller']['ros__parameters']
        act_time = ControllerRuntime(CONTROLLER_SPEC.resolve(
            {k: v for k, v in ran.items() if k in CONTROLLER_SPEC})).loop.act_time
        timing = command_timing(cmd.stamp, cmd.effort, js.stamp, js.effort[:, :2], act_time)
        print(f'  {rate:5.0f}  {len(js.stamp) / span:8.1f} {len(acted) / span:7.1f} | '
              f'{ms(hop)} | {ms(relay)} | {ms(tick)} | {wall[0]:.4f} / {wall[1]:.4f} | '
              f'{ref[0]:.4f} / {ref[1]:.4f}', flush=True)
        transit = cmd.log - cmd.stamp  # tick to recorder: the tick's compute and one hop
        print(f'         {mode}: {timing.row()} ({100 * timing.on_time_share:.1f} % on '
              f'time); tick -> recorder [ms] {ms(transit)}', flush=True)
        answered = instants_answered(acted, act_time, rate, 1.0, js.stamp[-1] - 0.5)
        shares = cpu_shares(data, 2.0, js.stamp[-1] - 0.5)
        floor = bare_timer_share(rate)
        print(f'         instants answered {100 * answered:.1f} %; CPU [% of a core]: '
              + ', '.join(f'{name.split(":")[0]} {100 * v:.0f}' for name, v in
                          sorted(shares.items()))
              + f'; a bare {rate:g} Hz rclpy timer {100 * floor:.0f}', flush=True)
        rows.append({'rate': rate, 'mode': mode, 'states_per_s': len(js.stamp) / span,
                     'commands_per_s': len(acted) / span,
                     'hop_ms_p99': float(np.percentile(hop, 99) * 1e3),
                     'relay_err_ms_p99': float(np.percentile(relay, 99) * 1e3),
                     'tick_err_ms_p99': float(np.percentile(tick, 99) * 1e3),
                     'rms_wall': wall, 'rms_reference': ref,
                     'commands_on_time': timing.on_time, 'commands_late': timing.late,
                     'commands_early': timing.early, 'commands_never': timing.never,
                     'commands_matched': timing.matched, 'instants_answered': answered,
                     'cpu_shares': shares, 'bare_timer_share': floor})
    (work / 'graph.json').write_text(json.dumps(rows, indent=2))
    print(f'  (bags and figures under {work})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
