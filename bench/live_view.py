"""What the live view costs a run: one lockstep scenario through ftc-run without it, with it
and no client, and with it and one Foxglove client subscribed to every channel, interleaved.

    python bench/live_view.py [--scenario FILE] [--seconds 30] [--reps 3]

Default scenario: the paper's 02_pdsmc_td05_predictor (case 3, PDSMC + predictor at td = 0.5 s
on the certified observer), for --seconds of plant time. Wall time = the run's own
wall_time_s (run.json: from the graph's start to the plant's end), so start-up of ftc-run and
the report are left out. Prints each run and the medians as ratios to the run without the
live view, measured in the same invocation, with the CPU time of the live view's process
beside that of the whole graph (less noisy than wall time on a shared machine); and checks
that each run's /joint_states are those of the first run (the live view changes nothing in
lockstep).
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _common import cpu_seconds, node_exe  # noqa: E402

VARIANTS = ('none', 'live, no client', 'live, 1 client (all topics)')


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class CpuWatch(threading.Thread):
    """CPU seconds of every process whose command line names `out` (the graph's nodes, by
    their params files), polled until stopped; the last reading of each counts."""

    def __init__(self, out: Path) -> None:
        super().__init__(daemon=True)
        self.key, self.cpu, self.done = str(out), {}, threading.Event()

    def run(self) -> None:
        while not self.done.wait(0.25):
            for pid in os.listdir('/proc'):
                if not pid.isdigit():
                    continue
                try:
                    with open(f'/proc/{pid}/cmdline', 'rb') as f:
                        cmd = f.read().decode(errors='replace')
                    if self.key in cmd and 'params-file' in cmd.replace('\0', ' '):
                        # argv: the venv's python, then the node's console script
                        name = next(a for a in cmd.split('\0') if '/lib/' in a).rsplit('/', 1)[-1]
                        self.cpu[int(pid)] = (name, cpu_seconds(int(pid)))
                except OSError:
                    continue

    def by_node(self) -> dict[str, float]:
        out: dict[str, float] = {}
        for name, sec in self.cpu.values():
            out[name] = out.get(name, 0.0) + sec
        return out


def run_once(scenario: Path, out: Path, variant: str) -> tuple[float, np.ndarray, dict, dict]:
    from ftc_analysis.bagdata import read_run
    from ftc_bringup.foxglove_client import FoxgloveClient
    cmd = [node_exe('ftc_bringup', 'ftc-run'), str(scenario), '--out', str(out), '--no-report']
    client = None
    if variant != 'none':
        port = _free_port()
        cmd += ['--live', str(port)]
        if 'client' in variant and 'no client' not in variant:
            client = FoxgloveClient(f'ws://127.0.0.1:{port}')
            client.start()
    watch = CpuWatch(out)
    watch.start()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
    watch.done.set()
    watch.join()
    if r.returncode != 0:
        raise SystemExit(f'ftc-run failed ({variant}):\n{r.stdout}{r.stderr}')
    counts = {}
    if client is not None:
        client.join(timeout=30)
        counts = client.counts()
    run = next(p for p in out.iterdir() if (p / 'run.json').exists())
    wall = json.loads((run / 'run.json').read_text())['wall_time_s']
    return wall, read_run(run / 'bag').get('/joint_states').position, counts, watch.by_node()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--scenario')
    ap.add_argument('--seconds', type=float, default=30.0, help='plant time per run')
    ap.add_argument('--reps', type=int, default=3)
    args = ap.parse_args(argv)
    import yaml
    from ament_index_python.packages import get_package_share_directory
    src = Path(args.scenario or Path(get_package_share_directory('ftc_bringup'), 'scenarios',
                                     'paper', '02_pdsmc_td05_predictor.yaml'))
    data = yaml.safe_load(src.read_text())
    data['duration'] = args.seconds
    tmp = Path(tempfile.mkdtemp(prefix='bench_live_'))
    scenario = tmp / src.name
    scenario.write_text(yaml.safe_dump(data))
    walls = {v: [] for v in VARIANTS}
    shares = {v: [] for v in VARIANTS}
    reference = None
    for rep in range(args.reps):
        for variant in VARIANTS:
            wall, q, counts, cpu = run_once(scenario, tmp / f'{rep}_{VARIANTS.index(variant)}',
                                            variant)
            share = cpu.get('live_view', 0.0) / max(sum(cpu.values()), 1e-9)
            shares[variant].append(share)
            if reference is None:
                reference = q
            same = q.shape == reference.shape and np.array_equal(q, reference)
            walls[variant].append(wall)
            got = f'; client got {sum(counts.values())} messages on {len(counts)} topics' \
                if counts else ''
            print(f'rep {rep + 1} {variant:28s} {wall:7.2f} s wall, graph CPU '
                  f'{sum(cpu.values()):6.1f} s (live view {100 * share:4.1f} %), /joint_states '
                  f"{'identical' if same else 'DIFFERENT'}{got}", flush=True)
            if not same:
                return 1
    base = float(np.median(walls['none']))
    print(f'\n{data["name"]}, {args.seconds:g} s of plant time, median of {args.reps}:')
    for variant in VARIANTS:
        m = float(np.median(walls[variant]))
        print(f'  {variant:28s} {m:7.2f} s wall  x{m / base:.3f}   live view '
              f'{100 * float(np.median(shares[variant])):4.1f} % of the graph CPU')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
