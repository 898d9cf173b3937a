"""The node boundary: an exception in a callback is caught, counted, reported, and the node
goes on (a malformed or hostile message must never take a node down)."""
from __future__ import annotations

from typing import Callable

from rclpy.node import Node

from .throttle import Throttled


class CallbackGuard:
    """Wraps callbacks; `errors` counts what each raised, `last` says what and why."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self.errors: dict[str, int] = {}
        self.last = ''

    def __call__(self, callback: Callable, name: str | None = None) -> Callable:
        name = name or callback.__name__.lstrip('_')
        log = Throttled(self._node.get_logger().error)

        def guarded(*args):
            try:
                return callback(*args)
            except Exception as exc:  # noqa: BLE001 - the boundary itself
                self.errors[name] = self.errors.get(name, 0) + 1
                self.last = f'{name}: {type(exc).__name__}: {exc}'
                log(f'{self.last} (counted; going on)')
        return guarded

    @property
    def total(self) -> int:
        return sum(self.errors.values())
