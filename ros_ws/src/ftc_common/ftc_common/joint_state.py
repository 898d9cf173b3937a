"""Reading sensor_msgs/JointState samples into (t, x, u) arrays, with the reason if not."""
from __future__ import annotations

import numpy as np
from sensor_msgs.msg import JointState

from manip_model import PLAUSIBLE

from .stamps import stamp_to_ns


def parse_joint_state(msg: JointState, names: list[str]):
    """(t [s], x (4,), u (2,)) from a JointState, or the reason it cannot be used."""
    try:
        idx = [msg.name.index(n) for n in names] if msg.name else [0, 1]
    except ValueError:
        return f'joint names {list(msg.name)} lack {names}'
    if len(msg.position) < 2 or len(msg.velocity) < 2 or max(idx) >= min(
            len(msg.position), len(msg.velocity)):
        return 'position or velocity missing'
    x = np.array([msg.position[idx[0]], msg.position[idx[1]],
                  msg.velocity[idx[0]], msg.velocity[idx[1]]], dtype=float)
    if len(msg.effort) <= max(idx):
        # the applied torque is part of the sample (DESIGN.md section 1): never assume zero
        return 'effort missing'
    u = np.array([msg.effort[idx[0]], msg.effort[idx[1]]], dtype=float)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
        return 'non-finite value'
    if not (np.all(np.abs(x) <= PLAUSIBLE) and np.all(np.abs(u) <= PLAUSIBLE)):
        return f'implausible value (beyond {PLAUSIBLE:g})'
    return stamp_to_ns(msg.header.stamp) * 1e-9, x, u
