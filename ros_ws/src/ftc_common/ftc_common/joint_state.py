"""Reading sensor_msgs/JointState samples into (t, x, u) arrays, with the reason if not."""
from __future__ import annotations

import math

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
    if len(msg.effort) <= max(idx):
        # the applied torque is part of the sample (DESIGN.md section 1): never assume zero
        return 'effort missing'
    i, j = idx
    # six floats: checked as floats (numpy's reductions cost more than the message here)
    values = (float(msg.position[i]), float(msg.position[j]), float(msg.velocity[i]),
              float(msg.velocity[j]), float(msg.effort[i]), float(msg.effort[j]))
    if not all(math.isfinite(v) for v in values):
        return 'non-finite value'
    if not all(abs(v) <= PLAUSIBLE for v in values):
        return f'implausible value (beyond {PLAUSIBLE:g})'
    return stamp_to_ns(msg.header.stamp) * 1e-9, np.array(values[:4]), np.array(values[4:])
