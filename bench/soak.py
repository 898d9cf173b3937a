"""Soak: the five-process graph on the wall clock for a long time, watching for leaks, growing
queues and lost samples.

    python bench/soak.py [--seconds 1800] [--rate 200] [--warmup 60] [--json OUT.json]

The scenario is the paper's PDSMC loop (fault case 2, the observer's estimate, td = 0.5 s)
repeated for --seconds of wall time. Every 5 s: each node's RSS (/proc/PID/status). At the end,
from the bag: samples missing from the grid of /joint_states, /joint_states_delayed and
/fault_observer/fault_estimate (one per sample, stamps k / rate: a hole is a lost sample), commands
recorded against the controller's own count, the relay's largest queue and the middleware's
sample-lost counts (/diagnostics). Printed: RSS per node after --warmup and at the end with the
growth in %, the goals (growth < 5 %, nothing lost, the queue bounded) and whether they hold.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

GOAL_RSS_GROWTH = 5.0  # [%]


def rss_kib(pid: int) -> int:
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    return 0


def scenario(seconds: float, rate: float) -> dict:
    return {'name': 'soak', 'duration': seconds,
            'rates': {'physics': 1000.0, 'publish': rate, 'control': rate},
            'plant': {'fault_case': 2}, 'network': {'delay': 0.5},
            'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
            'fault_estimate': 'observer',
            'observer': {'design': 'certified', 'jump_detection': True}}


def _holes(stamps: np.ndarray, rate: float) -> int:
    """Samples missing from a grid of period 1 / rate between the first and last stamp."""
    if stamps.size < 2:
        return 0
    k = np.round((stamps - stamps[0]) * rate).astype(int)
    return int(k[-1] + 1 - np.unique(k).size)


def bag_figures(bag: Path, rate: float) -> dict:
    from ftc_analysis.bagdata import read_run
    run = read_run(bag)
    out = {t: {'recorded': run.counts.get(t, 0), 'lost': _holes(run.get(t).stamp, rate)}
           for t in ('/joint_states', '/joint_states_delayed', '/fault_observer/fault_estimate')
           if run.get(t) is not None}
    d = run.diagnostics
    ctl = d.get('ftc_controller', {})
    relay = next((v for k, v in d.items() if k.startswith('netdelay_relay')), {})
    rec = d.get('ftc_bringup: recorder', {})
    # commands: one per controller tick; counted from the controller's first /diagnostics in
    # the bag on (the recorder subscribes a little after the controller starts ticking)
    first_stamp, first_ticks = _first_ticks(bag)
    cmd = run.get('/ftc_controller/command_stamped')
    after = int(np.count_nonzero(cmd.stamp + run.origin > first_stamp)) if cmd is not None else 0
    out['/ftc_controller/command_stamped'] = {
        'recorded': run.counts.get('/ftc_controller/command_stamped', 0),
        'lost': int(ctl.get('ticks', 0)) - first_ticks - after}
    return {'topics': out, 'loop': loop_figures(run),
            'relay_queue_last': int(relay.get('queue_length', -1)),
            'relay_dropped_by_bound': int(relay.get('dropped_by_bound', -1)),
            'middleware_lost': {'recorder': int(rec.get('samples_lost', 0)),
                                'observer': int(d.get('fault_observer', {}).get('samples_lost', 0)),
                                'controller': int(ctl.get('sample_samples_lost', 0))},
            'queue_max': _max_queue(bag)}


def loop_figures(run) -> dict:
    """How the loop did: tracking RMS against the reference the controller published (after
    the 5 s start transient) and the largest |f_hat| while the true fault is 0 (all of it is
    estimation error; late commands that act off the observer's input model show up here)."""
    js, cmd = run.get('/joint_states'), run.get('/ftc_controller/command_stamped')
    est, truth = run.get('/fault_observer/fault_estimate'), run.get('/plant/true_fault')
    out = {}
    if js is not None and cmd is not None and cmd.stamp.size > 1:
        ok = np.isfinite(cmd.position[:, 0])
        m = js.stamp > 5.0
        q_des = np.column_stack([np.interp(js.stamp[m], cmd.stamp[ok], cmd.position[ok, j])
                                 for j in range(2)])
        out['tracking_rms'] = np.sqrt(np.mean((js.position[m] - q_des) ** 2, 0)).tolist()
    if est is not None and truth is not None and truth.stamp.size > 1:
        f = np.interp(est.stamp, truth.stamp, truth.effort[:, 0])
        quiet = (est.stamp > 5.0) & (np.abs(f) == 0.0)
        error = np.abs(est.effort[quiet, 0])
        out['f_hat_max_without_fault'] = float(error.max()) if quiet.any() else float('nan')
        # a VM stall that delays a few commands shows as a brief excursion: the percentile
        # says whether the estimate is right the rest of the time
        out['f_hat_p99_without_fault'] = float(np.percentile(error, 99)) \
            if quiet.any() else float('nan')
    return out


def _first_ticks(bag: Path) -> tuple[float, int]:
    """(stamp [s], ticks) of the controller's first /diagnostics in the bag."""
    from rosbags.typesys import Stores, get_typestore

    from ftc_analysis.bagdata import open_bag
    store = get_typestore(Stores.ROS2_JAZZY)
    with open_bag(bag) as reader:
        conns = [c for c in reader.connections if c.topic == '/diagnostics']
        for conn, _, raw in reader.messages(connections=conns):
            msg = store.deserialize_cdr(raw, conn.msgtype)
            for st in msg.status:
                if st.name == 'ftc_controller':
                    ticks = next(int(kv.value) for kv in st.values if kv.key == 'ticks')
                    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, ticks
    return 0.0, 0


def _max_queue(bag: Path) -> int:
    """The relay's largest queue_length over the run's /diagnostics."""
    from rosbags.typesys import Stores, get_typestore

    from ftc_analysis.bagdata import open_bag
    store, worst = get_typestore(Stores.ROS2_JAZZY), -1
    with open_bag(bag) as reader:
        conns = [c for c in reader.connections if c.topic == '/diagnostics']
        for conn, _, raw in reader.messages(connections=conns):
            for st in store.deserialize_cdr(raw, conn.msgtype).status:
                if st.name.startswith('netdelay_relay'):
                    for kv in st.values:
                        if kv.key == 'queue_length':
                            worst = max(worst, int(kv.value))
    return worst


def soak(seconds: float, rate: float, warmup: float, work: Path, log=print) -> dict:
    from ftc_analysis.scenario import from_dict
    from ftc_bringup.runner import Graph
    from ftc_bringup.system import node_parameters

    scn = from_dict(scenario(seconds + 30.0, rate))  # the graph is stopped before its end
    out = work / 'soak'
    params = node_parameters(scn, str(out / 'bag'), 'wall')
    status = out / 'plant_status.json'
    params['plant'].update({'run_status_file': str(status), 'progress_period': 10.0})
    graph = Graph(out, params, dict(os.environ))
    graph.start_all()
    samples: dict[str, list[tuple[float, int]]] = {n: [] for n in graph.procs}
    t0 = time.monotonic()
    try:
        next_log = 0.0
        while (elapsed := time.monotonic() - t0) < seconds:
            dead = graph.dead()
            if dead:
                raise RuntimeError(f'{dead} exited during the soak; see {out / "logs"}')
            for name, proc in graph.procs.items():
                samples[name].append((elapsed, rss_kib(proc.pid)))
            if elapsed >= next_log:
                log(f'  {elapsed:6.0f} s: RSS ' + ', '.join(
                    f'{n} {v[-1][1] / 1024:.1f}' for n, v in samples.items()) + ' MiB')
                next_log += max(60.0, seconds / 10)
            time.sleep(5.0)
    finally:
        codes = graph.stop()
    figures = bag_figures(out / 'bag', rate)
    rss = {}
    for name, v in samples.items():
        after = [kib for t, kib in v if t >= warmup] or [v[-1][1]]
        rss[name] = {'warm_kib': after[0], 'end_kib': v[-1][1], 'max_kib': max(after),
                     'growth_pct': 100.0 * (v[-1][1] - after[0]) / after[0]}
    return {'seconds': seconds, 'rate': rate, 'warmup': warmup, 'rss': rss, **figures,
            'return_codes': codes}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=1800.0)
    ap.add_argument('--rate', type=float, default=200.0)
    ap.add_argument('--warmup', type=float, default=None,
                    help='RSS growth is measured from here on [s] (default min(60, seconds/3))')
    ap.add_argument('--json', help='write the figures here too')
    args = ap.parse_args()
    warmup = args.warmup if args.warmup is not None else min(60.0, args.seconds / 3)
    work = Path(tempfile.mkdtemp(prefix='bench_soak_'))
    print(f'bench/soak.py: {args.seconds:g} s on the wall clock at {args.rate:g} Hz, RSS growth '
          f'from {warmup:g} s; work dir {work}', flush=True)
    r = soak(args.seconds, args.rate, warmup, work, log=lambda m: print(m, flush=True))
    print('  node            RSS warm   RSS end    max [MiB]  growth')
    for name, v in r['rss'].items():
        print(f"  {name:15s} {v['warm_kib'] / 1024:8.1f} {v['end_kib'] / 1024:9.1f} "
              f"{v['max_kib'] / 1024:9.1f}  {v['growth_pct']:+6.2f} %")
    print('  topic                            recorded   lost')
    for topic, v in r['topics'].items():
        print(f"  {topic:32s} {v['recorded']:8d} {v['lost']:6d}")
    loop = r['loop']
    if loop:
        print(f"  loop: tracking RMS {np.round(loop.get('tracking_rms', []), 4).tolist()} rad "
              f"after 5 s; largest |f_hat| while the true fault is 0: "
              f"{loop.get('f_hat_max_without_fault', float('nan')):.3f} N m (99th percentile "
              f"{loop.get('f_hat_p99_without_fault', float('nan')):.3f})")
    print(f"  relay queue: max {r['queue_max']}, last {r['relay_queue_last']}, dropped by its "
          f"bound {r['relay_dropped_by_bound']}; middleware sample-lost {r['middleware_lost']}")
    growth_ok = all(v['growth_pct'] < GOAL_RSS_GROWTH for v in r['rss'].values())
    lost_ok = all(v['lost'] == 0 for v in r['topics'].values()) and not any(
        r['middleware_lost'].values())
    print(f"  goals: RSS growth < {GOAL_RSS_GROWTH:g} % {'held' if growth_ok else 'MISSED'}; "
          f"nothing lost {'held' if lost_ok else 'MISSED'}; relay queue bounded "
          f"{'held' if r['relay_dropped_by_bound'] == 0 else 'MISSED'}")
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=2))
    return 0 if growth_ok and lost_ok else 1


if __name__ == '__main__':
    sys.exit(main())
