"""The main() of every node: init, spin, clean shutdown (ros2/examples jazzy pattern)."""
from __future__ import annotations

import os
import sys
import time
from typing import Callable

import rclpy
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node


EXECUTORS = ('single_threaded', 'events')


def make_executor():
    """The executor named by FTC_EXECUTOR: 'events' (default) or 'single_threaded'.

    rclpy's experimental EventsExecutor costs about a third of the CPU per wake-up here (see
    bench/relay.py); its spin() busy-loops in this rclpy release, so it is driven by
    spin_once().
    """
    kind = os.environ.get('FTC_EXECUTOR', 'events')
    if kind not in EXECUTORS:
        raise ValueError(f'FTC_EXECUTOR must be one of {EXECUTORS}, got {kind!r}')
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


def flush_publishers(node: Node, timeout: float = 2.0) -> bool:
    """Wait until every reliable reader acknowledged what `node` published (at most
    `timeout` s in all): a node that ends its own run must not take samples that a slower
    reader (the recorder) has not yet received with it. True if all were acknowledged."""
    from rclpy.duration import Duration
    deadline = time.monotonic() + timeout
    ok = True
    for pub in list(node.publishers):
        left = max(0.0, deadline - time.monotonic())
        ok = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and ok
    return ok


def drain(executor, taken: Callable[[], int], quiet: float, limit: float) -> None:
    """Spin until `taken()` (how many messages the node has read) has not changed for
    `quiet` s, or `limit` s have passed: what the middleware already holds for a stopped node
    is read before it goes, not lost with its queue. A stall of this process ends nothing:
    each spin takes what is queued, and only a spin that finds nothing lets quiet pass."""
    start = quiet_since = time.monotonic()
    last = taken()
    while time.monotonic() - quiet_since < quiet and time.monotonic() - start < limit:
        executor.spin_once(timeout_sec=min(0.05, quiet))
        n = taken()
        if n != last:
            last, quiet_since = n, time.monotonic()


#: a stopped node that reads its input to the end (its `taken()`): until 0.1 s without a
#: message, at most 1 s (a live input would otherwise keep it running)
DRAIN_QUIET, DRAIN_LIMIT = 0.1, 1.0
#: a stopped node that holds messages for later (its `pending()`): at most this long [s]
PENDING_LIMIT = 5.0


def release_pending(executor, pending: Callable[[], float | None], limit: float) -> None:
    """Spin until `pending()` (seconds until the last message the node holds is due, or None
    when it holds none) is None, or past the time it first gave (at most `limit` s) and a
    margin: a stopped relay sends what it holds at its times instead of dropping it."""
    first = pending()
    if first is None:
        return
    end = time.monotonic() + min(first, limit) + 0.5
    while pending() is not None and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)


def run_node(make_node: Callable[[], Node], args=None) -> int:
    """Spin the node until SIGINT / SIGTERM, or until its `finished` future (if any) completes.

    The signals only set a flag that the spin loop reads (rclpy's own handler would raise
    KeyboardInterrupt inside whatever callback runs, which the EventsExecutor reports as
    FATAL, and shut the context down with messages still unsent); the node then waits for its
    readers' acknowledgements (flush_publishers) and shuts down. A node with a `taken()`
    method (how many messages it has read) first reads what its inputs already hold
    (`drain`): the observer's last estimates of a run then reach the recorder even when the
    observer, off the control path, lags the plant's end. A node with a `pending()` method
    (the relay: messages it holds for a later time) then takes no more input (`stop_input()`)
    and spins until it has sent them, at their times (`release_pending`). A constructor that
    raises ValueError (a rejected parameter) exits with status 2 and the reason on stderr,
    rather than a traceback.
    """
    import signal

    from rclpy.signals import SignalHandlerOptions
    stop: list[int] = []
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(signum))
    node = executor = None
    try:
        try:
            node = make_node()
        except (ValueError, ParameterException, InvalidParameterTypeException) as exc:
            print(f'error: {exc}', file=sys.stderr)
            return 2
        executor = make_executor()
        executor.add_node(node)
        finished = getattr(node, 'finished', None)
        while rclpy.ok() and not stop and not (finished is not None and finished.done()):
            executor.spin_once(timeout_sec=0.1)
        taken = getattr(node, 'taken', None)
        if stop and taken is not None and rclpy.ok():
            drain(executor, taken, DRAIN_QUIET, DRAIN_LIMIT)
        pending = getattr(node, 'pending', None)
        if stop and pending is not None and rclpy.ok():
            stop_input = getattr(node, 'stop_input', None)
            if stop_input is not None:
                stop_input()  # what came before the stop was drained above; nothing after
            release_pending(executor, pending, PENDING_LIMIT)
        if rclpy.ok():
            diagnostics = getattr(node, '_diag', None)  # a DiagnosticsPublisher
            if diagnostics is not None:
                diagnostics.publish()  # the final counters, before the readers are flushed
            flush_publishers(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
        release(executor, node)
    return 0


def release(executor, node: Node | None) -> None:
    """The end of a node's main(): the executor shut down before the node is destroyed (the
    EventsExecutor has middleware callbacks on the node's entities; a restarted recorder
    destroyed under it once hung until SIGKILL), then rclpy."""
    try:
        if executor is not None:
            executor.shutdown()
    finally:
        try:
            if node is not None:
                node.destroy_node()
        finally:
            rclpy.try_shutdown()
