"""Message classes from type names, for nodes that handle topics of any type (raw)."""
from __future__ import annotations

import importlib


def import_message_type(name: str):
    """'sensor_msgs/msg/JointState' (or 'sensor_msgs/JointState') -> the message class."""
    parts = name.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"message type must look like 'pkg/msg/Type', got {name!r}")
    try:
        return getattr(importlib.import_module(f'{parts[0]}.{parts[1]}'), parts[2])
    except (ImportError, AttributeError) as exc:
        raise ValueError(f'unknown message type {name!r}: {exc}') from exc
