"""What the live view forwards, ROS-free: which topics, and at most how often each, and what
it shows of the arm (ArmView).

Times are float seconds of a monotonic clock.
"""
from __future__ import annotations

import math

import numpy as np

SKIPPED_BY_DEFAULT = ('/rosout', '/parameter_events')


def parse_topic_rates(entries) -> dict[str, float]:
    """['TOPIC=HZ', ...] (empty strings ignored) -> {topic: Hz}; raises ValueError with the
    reason on a malformed entry."""
    out = {}
    for e in entries:
        if not e:
            continue
        topic, sep, rate = e.partition('=')
        try:
            hz = float(rate)
        except ValueError:
            hz = math.nan
        if not sep or not topic.startswith('/') or not (math.isfinite(hz) and hz >= 0.0):
            raise ValueError(f"topic_max_rates entries are 'TOPIC=HZ' with HZ >= 0, got {e!r}")
        out[topic] = hz
    return out


def offered(topic: str, wanted: list[str]) -> bool:
    """Whether a graph topic is offered to clients: named in `wanted`, or, when `wanted` is
    empty, any topic but the graph's plumbing."""
    return topic in wanted if wanted else topic not in SKIPPED_BY_DEFAULT


class RateLimit:
    """At most `rate` [Hz] messages through (0 = all); `skipped` counts the rest. A message is
    let through when a period has passed since the last one let through, so a burst after a
    stall is not replayed at full rate."""

    def __init__(self, rate: float) -> None:
        self.period = 1.0 / rate if rate > 0.0 else 0.0
        self._next = -math.inf
        self.passed = 0
        self.skipped = 0

    @property
    def next_allowed(self) -> float:
        """The earliest time [s] the next message may pass."""
        return self._next

    def allow(self, now: float) -> bool:
        if now < self._next:
            self.skipped += 1
            return False
        self._next = now + self.period
        self.passed += 1
        return True


GHOST_PREFIX = 'ghost/'  # the frames of the desired pose: a second URDF layer's frame prefix
#: the live view's own channels (not ROS topics, not recorded): the URDF, the links' transforms
DESCRIPTION, ARM_TF = '/robot_description', '/live_view/arm_tf'


class ArmView:
    """What the live view shows of the arm, as ROS messages serialized to CDR (rosbags'
    typestore `store`): its URDF (std_msgs/String, /robot_description as robot_state_publisher
    offers it) and the links' transforms (tf2_msgs/TFMessage, each link in the URDF root's
    frame) from Pinocchio's forward kinematics (manip_model.urdf_arm) of a JointState's
    positions, and of the desired pose `desired(t)` at the sample's plant time t (stamp minus
    the plant's time origin) under GHOST_PREFIX, its root joined to the arm's by an identity."""

    def __init__(self, arm, store, desired=None) -> None:
        self.arm, self.store, self.desired = arm, store, desired
        self.bad = 0  # JointStates that could not be shown (names, lengths, non-finite)
        t = store.types
        self._time, self._header = t['builtin_interfaces/msg/Time'], t['std_msgs/msg/Header']
        self._vec, self._quat = t['geometry_msgs/msg/Vector3'], t['geometry_msgs/msg/Quaternion']
        self._tf = t['geometry_msgs/msg/Transform']
        self._stamped = t['geometry_msgs/msg/TransformStamped']
        self._msg = t['tf2_msgs/msg/TFMessage']
        self.description = bytes(store.serialize_cdr(t['std_msgs/msg/String'](data=arm.urdf),
                                                     'std_msgs/msg/String'))

    def _transform(self, stamp, parent: str, child: str, p, xyzw):
        return self._stamped(
            header=self._header(stamp=stamp, frame_id=parent), child_frame_id=child,
            transform=self._tf(translation=self._vec(x=float(p[0]), y=float(p[1]),
                                                     z=float(p[2])),
                               rotation=self._quat(x=float(xyzw[0]), y=float(xyzw[1]),
                                                   z=float(xyzw[2]), w=float(xyzw[3]))))

    def positions(self, names, position) -> np.ndarray | None:
        """The arm's joint positions from a JointState's names and positions (by name; in
        order when it names none), or None (counted in `bad`)."""
        arm = self.arm
        try:
            if len(names):
                q = np.array([position[list(names).index(n)] for n in arm.joint_names], float)
            else:
                q = np.asarray(position[:arm.n], dtype=float)
        except (ValueError, IndexError):
            q = None
        if q is None or q.shape != (arm.n,) or not np.all(np.isfinite(q)):
            self.bad += 1
            return None
        return q

    def tf_message(self, stamp_ns: int, q: np.ndarray, origin_ns: int | None = 0) -> bytes:
        """The TFMessage (CDR) of the arm at q and of the ghost at desired(t), stamped; no
        ghost while the plant's time origin is not known (None)."""
        stamp = self._time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
        root = self.arm.root_link
        out = [self._transform(stamp, root, link, p, xyzw)
               for link, p, xyzw in self.arm.transforms(q)]
        if self.desired is not None and origin_ns is not None:
            q_des = np.asarray(self.desired((stamp_ns - origin_ns) * 1e-9), dtype=float)
            if q_des.shape == (self.arm.n,) and np.all(np.isfinite(q_des)):
                ghost = GHOST_PREFIX + root
                out.append(self._transform(stamp, root, ghost, (0.0, 0.0, 0.0),
                                           (0.0, 0.0, 0.0, 1.0)))
                out += [self._transform(stamp, ghost, GHOST_PREFIX + link, p, xyzw)
                        for link, p, xyzw in self.arm.transforms(q_des)]
        return bytes(self.store.serialize_cdr(self._msg(transforms=out),
                                              'tf2_msgs/msg/TFMessage'))


def load_robot(robot: str, link_lengths, joint_names=('joint1', 'joint2'),
               gravity: float = 9.81):
    """The arm the live view shows: 'two_link' (the paper's arm with these link lengths [m]
    and joint names), a name of manip_model.urdf_arm.ROBOTS or a URDF path; raises ValueError
    with one line."""
    from manip_model import ParameterError, TwoLinkArm
    from manip_model.urdf_arm import arm_from_urdf_text, load_arm, two_link_urdf
    try:
        if robot == 'two_link':
            l1, l2 = (float(v) for v in link_lengths)
            return arm_from_urdf_text(two_link_urdf(TwoLinkArm(l1=l1, l2=l2),
                                                    joint_names=tuple(joint_names)),
                                      'two_link', gravity)
        return load_arm(robot)
    except (ParameterError, ValueError, TypeError) as exc:
        raise ValueError(f'robot {robot!r}: {exc}') from None
