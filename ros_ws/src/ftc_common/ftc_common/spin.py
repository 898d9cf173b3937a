"""The main() of every node: init, spin, clean shutdown (ros2/examples jazzy pattern)."""
from __future__ import annotations

import sys
from typing import Callable

import rclpy
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def run_node(make_node: Callable[[], Node], args=None) -> int:
    """Spin the node until shutdown, or until its `finished` future (if any) completes.

    A constructor that raises ValueError (a rejected parameter) exits with status 2 and the
    reason on stderr, rather than a traceback.
    """
    rclpy.init(args=args)
    node = None
    try:
        try:
            node = make_node()
        except (ValueError, ParameterException, InvalidParameterTypeException) as exc:
            print(f'error: {exc}', file=sys.stderr)
            return 2
        finished = getattr(node, 'finished', None)
        if finished is None:
            rclpy.spin(node)
        else:
            rclpy.spin_until_future_complete(node, finished)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
