"""Small helpers shared by the benchmark scripts (process CPU, percentiles, subprocesses)."""
from __future__ import annotations

import os
import subprocess

import numpy as np

CLK_TCK = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] of a process, from /proc."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def stats_ms(values_s) -> dict:
    v = np.asarray(values_s, dtype=float) * 1e3
    if v.size == 0:
        return {'median': float('nan'), 'p99': float('nan'), 'max': float('nan')}
    return {'median': float(np.median(v)), 'p99': float(np.percentile(v, 99)),
            'max': float(np.max(v))}


def start(cmd: list[str]) -> subprocess.Popen:
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def stop(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    from ftc_common.processes import stop_process
    stop_process(proc, timeout)


def node_exe(package: str, executable: str) -> str:
    from ftc_common.processes import node_executable
    return node_executable(package, executable)


def fmt(d: dict) -> str:
    return ' '.join(f'{k} {v:8.3f}' for k, v in d.items())

