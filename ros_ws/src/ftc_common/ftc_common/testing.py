"""Helpers for tests that run real nodes in an rclpy executor (no middleware mocks)."""
from __future__ import annotations

import os
import time
from contextlib import contextmanager
from typing import Callable, Iterator

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor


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


def spin_until(executor, predicate: Callable[[], bool], timeout: float) -> bool:
    """Spin until predicate() is true or `timeout` wall seconds pass; returns predicate()."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.01)
    return predicate()
