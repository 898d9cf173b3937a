"""Helpers for tests that run real nodes in an rclpy executor (no middleware mocks)."""
from __future__ import annotations

import os
import time
from contextlib import contextmanager
from typing import Callable, Iterator

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from .processes import node_executable, stop_process  # noqa: F401 - re-exported


@contextmanager
def ros_context() -> Iterator[tuple[Context, SingleThreadedExecutor]]:
    """A private rclpy context (ROS_DOMAIN_ID from the environment) with an executor."""
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '0')))
    executor = SingleThreadedExecutor(context=ctx)
    try:
        yield ctx, executor
    finally:
        for node in list(executor.get_nodes()):
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=ctx)


def params(**values) -> list:
    """parameter_overrides for a node constructor from keyword arguments."""
    from rclpy.parameter import Parameter
    return [Parameter(k, value=v) for k, v in values.items()]


def spin_until(executor, predicate: Callable[[], bool], timeout: float) -> bool:
    """Spin until predicate() is true or `timeout` wall seconds pass; returns predicate()."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.01)
    return predicate()


def _ros_value(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(_ros_value(v) for v in value) + ']'
    return str(value)


class NodeProcess:
    """A node started from the install space in its own process, stopped with SIGINT."""

    def __init__(self, package: str, executable: str, params: dict | None = None,
                 name: str | None = None, params_file: str | None = None) -> None:
        import subprocess
        import tempfile
        cmd = [node_executable(package, executable), '--ros-args']
        if name:
            cmd += ['-r', f'__node:={name}']
        if params_file:
            cmd += ['--params-file', params_file]
        for key, value in (params or {}).items():
            cmd += ['-p', f'{key}:={_ros_value(value)}']
        self.cmd = cmd
        self._log = tempfile.TemporaryFile(mode='w+')
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT, text=True)

    def output(self) -> str:
        self._log.seek(0)
        return self._log.read()

    def stop(self, timeout: float = 10.0) -> int:
        return stop_process(self.proc, timeout)

    def __enter__(self) -> 'NodeProcess':
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def run_lockstep(scenario: dict, base, timeout: float = 600.0):
    """Run `scenario` (a dict with a `name`) through the graph in lockstep with `ftc-run`
    into base/out (no report) and return the run's directory, base/out/<name>. Lockstep
    results do not depend on the executor; the events one is the faster here."""
    import subprocess
    from pathlib import Path

    import yaml
    base = Path(base)
    path = base / f"{scenario['name']}.yaml"
    path.write_text(yaml.safe_dump(scenario))
    r = subprocess.run([node_executable('ftc_bringup', 'ftc-run'), str(path), '--out',
                        str(base / 'out'), '--no-report'], capture_output=True, text=True,
                       env={**os.environ, 'FTC_EXECUTOR': 'events'}, timeout=timeout)
    assert r.returncode == 0, r.stdout + r.stderr
    return base / 'out' / scenario['name']
