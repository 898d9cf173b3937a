"""A serial arm from its URDF, on Pinocchio: the rigid-body dynamics of eq. (1) for n joints.

    M(q) ddq + C(q, dq) dq + g(q) = tau        q, dq, ddq in rad, rad/s, rad/s^2 (m, m/s for
                                               prismatic joints), tau in N m (N)

M is Pinocchio's CRBA (symmetrized: CRBA fills the upper triangle), C its Coriolis matrix
(the Christoffel one: M_dot - 2 C is skew), g its generalized gravity, C dq + g its
nonLinearEffects (RNEA at ddq = 0), the forward dynamics its ABA, the inverse dynamics its
RNEA, and Y(q, dq, ddq) its joint-torque regressor (tau = Y theta, theta the links' ten inertial
parameters each). Joint names, effort, velocity and position limits are the URDF's.

`load_arm(spec)` takes an arm of example-robot-data by name (ROBOTS: 'panda', 'ur5') or a URDF
path, and refuses with one line naming the problem: a file that does not parse, a closed loop
(a link with two parent joints), no actuated joint, a joint that is not revolute or prismatic
(continuous joints have no position limits), or one without effort, velocity or position
limits. Joints listed in `locked` are fixed at `locked_at` (the Panda's fingers by default).
"""
from __future__ import annotations

import math
import site
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ModelError, ParameterError, ShapeError

#: the arms of example-robot-data known by name: (URDF under its robots/ folder, joints locked)
ROBOTS = {
    'panda': ('panda_description/urdf/panda.urdf',
              ('panda_finger_joint1', 'panda_finger_joint2')),
    'ur5': ('ur_description/urdf/ur5_robot.urdf', ()),
}
ACTUATED = ('revolute', 'prismatic')
TWO_LINK_ROOT = 'base_link'  # the root link of two_link_urdf
UNACTUATED = ('fixed',)


class UrdfError(ParameterError):
    """A URDF that cannot be an arm here; its message is one line naming the problem."""


def robots_dir() -> Path:
    """example-robot-data's robots/ folder: its ROS package's share (ros-jazzy-example-robot-
    data), or where its PyPI wheel installs it (under cmeel.prefix)."""
    try:
        from ament_index_python.packages import get_package_share_directory
        d = Path(get_package_share_directory('example-robot-data')) / 'robots'
        if d.is_dir():
            return d
    except Exception:  # noqa: BLE001 - not on the ament index (the PyPI wheel's case)
        pass
    roots = [Path(p) for p in (*site.getsitepackages(), site.getusersitepackages(), *sys.path)
             if p]
    for root in roots:
        d = root / 'cmeel.prefix' / 'share' / 'example-robot-data' / 'robots'
        if d.is_dir():
            return d
    raise UrdfError('example-robot-data is not installed (pip install example-robot-data): '
                    'give the URDF as a path instead')


def urdf_path(spec: str) -> tuple[Path, tuple[str, ...]]:
    """(the URDF file, the joints locked by default) of a name in ROBOTS or a path."""
    if spec in ROBOTS:
        rel, locked = ROBOTS[spec]
        return robots_dir() / rel, locked
    path = Path(spec).expanduser()
    if not path.is_file():
        raise UrdfError(f'URDF {spec!r}: no such file, and not one of {sorted(ROBOTS)}')
    return path, ()


def check_urdf(text: str, source: str, locked=()) -> list[str]:
    """The actuated joints (URDF order), after the checks that need the XML itself; raises
    UrdfError with one line."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise UrdfError(f'URDF {source}: does not parse: {exc}') from None
    if root.tag != 'robot':
        raise UrdfError(f'URDF {source}: the root element is <{root.tag}>, not <robot>')
    parents: dict[str, str] = {}
    actuated = []
    for joint in root.findall('joint'):  # direct children: <transmission> holds <joint>s too
        name, kind = joint.get('name'), joint.get('type')
        parent, child = joint.find('parent'), joint.find('child')
        if name is None or parent is None or child is None:
            raise UrdfError(f'URDF {source}: a joint without a name, parent or child')
        c = child.get('link')
        if c in parents:
            raise UrdfError(f'URDF {source}: a closed loop: link {c!r} has two parent joints '
                            f'({parents[c]!r} and {name!r}); only serial (tree) arms')
        parents[c] = name
        if kind in UNACTUATED or name in locked:
            continue
        if kind not in ACTUATED:
            raise UrdfError(f'URDF {source}: joint {name!r} is {kind}: only revolute and '
                            'prismatic joints (with limits) are actuated here')
        limit = joint.find('limit')
        if limit is None:
            raise UrdfError(f'URDF {source}: joint {name!r} has no <limit>')
        for attr in ('effort', 'velocity', 'lower', 'upper'):
            try:
                value = float(limit.get(attr, 'nan'))
            except ValueError:
                value = math.nan
            if not math.isfinite(value) or (attr in ('effort', 'velocity') and value <= 0.0):
                raise UrdfError(f'URDF {source}: joint {name!r} has no {attr} limit')
        if not float(limit.get('lower')) < float(limit.get('upper')):
            raise UrdfError(f'URDF {source}: joint {name!r} has lower >= upper')
        actuated.append(name)
    movable = {j.get('name') for j in root.findall('joint') if j.get('type') in ACTUATED}
    unknown = sorted(set(locked) - movable)
    if unknown:
        raise UrdfError(f'URDF {source}: no revolute or prismatic joints {unknown} to lock')
    if not actuated:
        raise UrdfError(f'URDF {source}: no actuated joint')
    return actuated


@dataclass
class UrdfArm:
    """An n-joint serial arm (a Pinocchio model built from a URDF). The matrix methods take
    q, dq (shape (n,)) and return ndarrays; they are not thread-safe (one Pinocchio data)."""

    model: object
    urdf: str                      # the URDF text (what the live view publishes)
    source: str                    # its name or path
    locked: dict = field(default_factory=dict)  # joint -> the position it is fixed at

    def __post_init__(self) -> None:
        import pinocchio as pin
        self._pin = pin
        self.data = self.model.createData()
        m = self.model
        self.n = m.nv
        self.joint_names = [m.names[i] for i in range(1, m.njoints)]
        self.effort_limit = np.array(m.effortLimit, dtype=float)
        self.velocity_limit = np.array(m.velocityLimit, dtype=float)
        self.lower = np.array(m.lowerPositionLimit, dtype=float)
        self.upper = np.array(m.upperPositionLimit, dtype=float)
        root = ET.fromstring(self.urdf)
        children = {j.find('child').get('link') for j in root.findall('joint')}
        roots = [link.get('name') for link in root.findall('link')
                 if link.get('name') not in children]
        self.root_link = roots[0]  # Pinocchio's universe frame is this link's

    def _vec(self, x, name: str) -> np.ndarray:
        v = np.asarray(x, dtype=float).reshape(-1)
        if v.shape != (self.n,):
            raise ShapeError(f'{name} must have {self.n} entries ({self.source}), '
                             f'got {v.shape[0]}')
        if not np.all(np.isfinite(v)):
            raise ModelError(f'{name} has a non-finite entry')
        return v

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) [kg m^2], symmetric positive definite (CRBA)."""
        M = self._pin.crba(self.model, self.data, self._vec(q, 'q'))
        return np.triu(M) + np.triu(M, 1).T

    def coriolis_matrix(self, q, dq) -> np.ndarray:
        """C(q, dq) [N m s] with M_dot - 2 C skew."""
        return self._pin.computeCoriolisMatrix(self.model, self.data, self._vec(q, 'q'),
                                               self._vec(dq, 'dq')).copy()

    def gravity(self, q) -> np.ndarray:
        """g(q) [N m]."""
        return self._pin.computeGeneralizedGravity(self.model, self.data,
                                                   self._vec(q, 'q')).copy()

    def nonlinear_effects(self, q, dq) -> np.ndarray:
        """C(q, dq) dq + g(q) [N m] (RNEA at ddq = 0)."""
        return self._pin.nonLinearEffects(self.model, self.data, self._vec(q, 'q'),
                                          self._vec(dq, 'dq')).copy()

    def inverse_dynamics(self, q, dq, ddq) -> np.ndarray:
        """tau [N m] of eq. (1) (RNEA)."""
        return self._pin.rnea(self.model, self.data, self._vec(q, 'q'), self._vec(dq, 'dq'),
                              self._vec(ddq, 'ddq')).copy()

    def forward_dynamics(self, q, dq, tau) -> np.ndarray:
        """ddq [rad/s^2] of eq. (1) under tau (ABA)."""
        return self._pin.aba(self.model, self.data, self._vec(q, 'q'), self._vec(dq, 'dq'),
                             self._vec(tau, 'tau')).copy()

    def regressor(self, q, dq, ddq) -> np.ndarray:
        """Y(q, dq, ddq), (n, 10 n): tau = Y theta with theta = inertial_parameters()."""
        return self._pin.computeJointTorqueRegressor(
            self.model, self.data, self._vec(q, 'q'), self._vec(dq, 'dq'),
            self._vec(ddq, 'ddq')).copy()

    def inertial_parameters(self) -> np.ndarray:
        """theta (10 n,): per link m, m c, and the inertia about the joint frame's origin
        (Pinocchio's dynamic parameters)."""
        return np.concatenate([self.model.inertias[i].toDynamicParameters()
                               for i in range(1, self.model.njoints)])

    def energy(self, q, dq) -> float:
        """Kinetic plus potential energy [J]."""
        q, dq = self._vec(q, 'q'), self._vec(dq, 'dq')
        return float(self._pin.computeKineticEnergy(self.model, self.data, q, dq)
                     + self._pin.computePotentialEnergy(self.model, self.data, q))

    def link_placements(self, q) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """{link (body frame) name: (R (3, 3), p (3,) [m])} in the URDF's root frame."""
        pin = self._pin
        pin.framesForwardKinematics(self.model, self.data, self._vec(q, 'q'))
        out = {}
        for i, frame in enumerate(self.model.frames):
            if frame.type == pin.FrameType.BODY:
                M = self.data.oMf[i]
                out[frame.name] = (M.rotation.copy(), M.translation.copy())
        return out

    def transforms(self, q) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """[(link, p (3,) [m], unit quaternion (x, y, z, w))] of every link but the root, each
        in the root link's frame: what a TF tree of the arm at q holds."""
        out = []
        for name, (R, p) in self.link_placements(q).items():
            if name != self.root_link:
                out.append((name, p, self._pin.Quaternion(R).coeffs().copy()))
        return out

    def middle(self) -> np.ndarray:
        """The middle of the position limits [rad]: a start pose inside them."""
        return 0.5 * (self.lower + self.upper)


def _pinocchio_model(text: str, source: str):
    """Pinocchio's model of checked URDF text; UrdfError in one line if it refuses it."""
    import pinocchio as pin
    try:
        return pin.buildModelFromXML(text)
    except (RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UrdfError(f'URDF {source}: Pinocchio refuses it: {first}') from None


def two_link_urdf(arm, effort: float = 300.0, velocity: float = 50.0,
                  joint_names=('joint1', 'joint2')) -> str:
    """The paper's two-link arm (a TwoLinkArm: link i of length l_i along its x, its mass
    m_i at its end, no rotational inertia) as a URDF: both joints about -y, so that q = 0 is
    horizontal and q1 > 0 raises the arm against gravity along -z (section 5's g(q)).
    Friction is not in it (the URDF's <dynamics> is not read). The paper's arm has no joint
    limits: the URDF's are +-2 pi (its trajectory reaches 5.4 rad), `effort` [N m] (the
    plant's default saturation) and `velocity` [rad/s], bounds for viewers and planners that
    nothing here enforces. What a viewer draws, and Pinocchio's model of the same arm."""
    def link(name, length, mass):
        length, mass = float(length), float(mass)  # numpy floats would print as np.float64(..)
        box = (f'<visual><origin xyz="{length / 2!r} 0 0"/><geometry><box size="{length!r} '
               '0.04 0.04"/></geometry></visual>') if length else ''
        inertial = (f'<inertial><origin xyz="{length!r} 0 0"/><mass value="{mass!r}"/>'
                    '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>'
                    if mass else '')
        return f'<link name="{name}">{inertial}{box}</link>'

    def joint(name, parent, child, x):
        return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
                f'<child link="{child}"/><origin xyz="{float(x)!r} 0 0"/><axis xyz="0 -1 0"/>'
                f'<limit effort="{float(effort)!r}" velocity="{float(velocity)!r}" '
                f'lower="{-2 * math.pi!r}" upper="{2 * math.pi!r}"/></joint>')

    return ('<?xml version="1.0"?>\n<robot name="two_link">'
            + link(TWO_LINK_ROOT, 0.0, 0.0) + link('link1', arm.l1, arm.m1)
            + link('link2', arm.l2, arm.m2)
            + joint(joint_names[0], TWO_LINK_ROOT, 'link1', 0.0)
            + joint(joint_names[1], 'link1', 'link2', arm.l1) + '</robot>\n')


def arm_from_urdf_text(text: str, source: str, gravity: float | None = None) -> UrdfArm:
    """An UrdfArm of URDF text (no joints locked); `gravity` [m/s^2] along -z if given
    (Pinocchio's default is 9.81)."""
    check_urdf(text, source)
    model = _pinocchio_model(text, source)
    if gravity is not None:
        model.gravity.linear = np.array([0.0, 0.0, -float(gravity)])
    return UrdfArm(model, text, source)


def load_arm(spec: str, locked=None, locked_at=None) -> UrdfArm:
    """The arm of ROBOTS[spec] or of the URDF at path `spec`, with `locked` joints (default:
    the robot's, e.g. the Panda's fingers) fixed at `locked_at` (default 0); raises UrdfError
    with one line naming the problem."""
    path, default_locked = urdf_path(spec)
    locked = tuple(default_locked if locked is None else locked)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise UrdfError(f'URDF {spec!r}: cannot be read: {exc}') from None
    check_urdf(text, repr(spec), locked)
    import pinocchio as pin
    model = _pinocchio_model(text, repr(spec))
    at = np.zeros(len(locked)) if locked_at is None else np.asarray(locked_at, dtype=float)
    if at.shape != (len(locked),):
        raise ShapeError(f'locked_at must have {len(locked)} entries, got {at.size}')
    if locked:
        q0 = pin.neutral(model)
        ids = []
        for name, value in zip(locked, at):
            jid = model.getJointId(name)
            ids.append(jid)
            q0[model.joints[jid].idx_q] = value
        model = pin.buildReducedModel(model, ids, q0)
    for i in range(1, model.njoints):
        j = model.joints[i]
        if j.nq != 1 or j.nv != 1:
            raise UrdfError(f'URDF {spec!r}: joint {model.names[i]!r} has {j.nq} position '
                            'coordinates: only one-degree-of-freedom joints')
    return UrdfArm(model, text, str(spec), dict(zip(locked, at.tolist())))
