"""Reading sensor_msgs/JointState samples into (t, x, u) arrays, with the reason if not."""
from __future__ import annotations

import math

import numpy as np
from sensor_msgs.msg import JointState

from manip_model import PLAUSIBLE

from . import cdr
from .stamps import stamp_to_ns


def parse_joint_state(msg: JointState, names: list[str]):
    """(t [s], x (4,), u (2,)) from a JointState, or the reason it cannot be used."""
    out = _checked(stamp_to_ns(msg.header.stamp), msg.name, msg.position, msg.velocity,
                   msg.effort, names)
    return out if isinstance(out, str) else (out[0] * 1e-9, out[1], out[2])


def parse_joint_state_cdr(data: bytes, names: list[str]):
    """(stamp [int ns], x (4,), u (2,)) from a CDR-serialized JointState (as a raw
    subscription hands it over), or the reason it cannot be used: the rules of
    parse_joint_state, without building a message (ftc_common.cdr)."""
    try:
        fields = cdr.joint_state(data)
    except cdr.CdrError as exc:
        return f'not a readable JointState ({exc})'
    return _checked(*fields, names)


def _checked(stamp_ns: int, msg_names, position, velocity, effort, names: list[str]):
    try:
        idx = [msg_names.index(n) for n in names] if len(msg_names) else [0, 1]
    except ValueError:
        return f'joint names {list(msg_names)} lack {names}'
    if len(position) < 2 or len(velocity) < 2 or max(idx) >= min(len(position), len(velocity)):
        return 'position or velocity missing'
    if len(effort) <= max(idx):
        # the applied torque is part of the sample (DESIGN.md section 1): never assume zero
        return 'effort missing'
    i, j = idx
    # six floats: checked as floats (numpy's reductions cost more than the message here)
    values = (float(position[i]), float(position[j]), float(velocity[i]), float(velocity[j]),
              float(effort[i]), float(effort[j]))
    if not all(math.isfinite(v) for v in values):
        return 'non-finite value'
    if not all(abs(v) <= PLAUSIBLE for v in values):
        return f'implausible value (beyond {PLAUSIBLE:g})'
    return stamp_ns, np.array(values[:4]), np.array(values[4:])
