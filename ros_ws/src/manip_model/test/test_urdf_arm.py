"""Arms from their URDF (manip_model.urdf_arm), the Franka Panda and the UR5 of
example-robot-data: the model's properties on random states inside the joint limits (M
symmetric positive definite and equal to the inverse dynamics' columns, M_dot - 2 C skew with
M_dot by finite differences, the forward dynamics inverting the inverse, the regressor
reproducing the torques, energy conserved without input), and the URDFs that are refused with
one line naming the problem."""
from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip('pinocchio')

from manip_model import ModelError, ShapeError  # noqa: E402
from manip_model.integrators import rk4_integrate  # noqa: E402
from manip_model.urdf_arm import ROBOTS, UrdfError, load_arm, robots_dir  # noqa: E402

try:
    robots_dir()
except UrdfError:  # pragma: no cover - example-robot-data is a pinned dependency
    pytest.skip('example-robot-data is not installed', allow_module_level=True)

JOINTS = {'panda': 7, 'ur5': 6}


@pytest.fixture(scope='module', params=sorted(ROBOTS))
def arm(request):
    return load_arm(request.param)


def _states(arm, k: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    for _ in range(k):
        q = rng.uniform(arm.lower, arm.upper)
        dq = rng.uniform(-1.0, 1.0, arm.n) * arm.velocity_limit
        yield q, dq, rng.normal(size=arm.n) * 3.0


def test_joints_and_limits_are_the_urdfs(arm):
    assert arm.n == JOINTS[arm.source] == len(arm.joint_names)
    assert np.all(arm.effort_limit > 0) and np.all(arm.velocity_limit > 0)
    assert np.all(arm.lower < arm.upper)
    if arm.source == 'panda':  # the fingers are locked, the seven arm joints stay
        assert arm.joint_names == [f'panda_joint{i}' for i in range(1, 8)]
        assert arm.effort_limit.tolist() == [87.0] * 4 + [12.0] * 3
        assert set(arm.locked) == {'panda_finger_joint1', 'panda_finger_joint2'}


def test_mass_matrix_is_spd_and_the_inverse_dynamics_columns(arm):
    for q, dq, _ in _states(arm, 20):
        M = arm.mass_matrix(q)
        assert np.array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0.0
        # column i of M: RNEA with ddq = e_i minus RNEA with ddq = 0, at dq = 0
        zero = np.zeros(arm.n)
        cols = np.column_stack([arm.inverse_dynamics(q, zero, e) - arm.gravity(q)
                                for e in np.eye(arm.n)])
        assert np.allclose(M, cols, atol=1e-10)


def test_m_dot_minus_two_c_is_skew(arm):
    eps = 1e-6
    for q, dq, _ in _states(arm, 20, seed=1):
        M_dot = (arm.mass_matrix(q + eps * dq) - arm.mass_matrix(q - eps * dq)) / (2 * eps)
        S = M_dot - 2.0 * arm.coriolis_matrix(q, dq)
        scale = np.abs(M_dot).max() + 1.0
        assert np.abs(S + S.T).max() < 1e-6 * scale  # the finite difference's error
        assert np.allclose(arm.nonlinear_effects(q, dq),
                           arm.coriolis_matrix(q, dq) @ dq + arm.gravity(q), atol=1e-10)


def test_forward_dynamics_inverts_the_inverse_and_the_regressor_gives_the_torque(arm):
    theta = arm.inertial_parameters()
    assert theta.shape == (10 * arm.n,)
    for q, dq, ddq in _states(arm, 20, seed=2):
        tau = arm.inverse_dynamics(q, dq, ddq)
        assert np.allclose(arm.forward_dynamics(q, dq, tau), ddq, atol=1e-8)
        assert np.allclose(arm.regressor(q, dq, ddq) @ theta, tau, atol=1e-9)
        M, h = arm.mass_matrix(q), arm.nonlinear_effects(q, dq)
        assert np.allclose(M @ ddq + h, tau, atol=1e-9)


def test_energy_is_conserved_without_input(arm):
    """10 s of free motion under gravity (RK4 on ABA at 2 kHz): the energy drifts by less
    than 1e-6 of its value (at 1 kHz the Panda's light wrist, swinging fast, drifts by
    2e-6)."""
    q0 = arm.middle() + 0.2
    x0 = np.concatenate([q0, 0.3 * np.ones(arm.n)])
    tau = np.zeros(arm.n)
    n = arm.n

    def f(_t, x):
        return np.concatenate([x[n:], arm.forward_dynamics(x[:n], x[n:], tau)])

    xs = rk4_integrate(f, 0.0, x0, 5e-4, 20_000)
    E = np.array([arm.energy(x[:n], x[n:]) for x in xs[::100]])
    scale = abs(E[0]) + 1.0  # [J]
    assert np.abs(E - E[0]).max() < 1e-6 * scale, (np.abs(E - E[0]).max(), E[0])
    # and it moved: not a trivially conserved rest
    assert np.abs(xs[-1, :n] - q0).max() > 0.1


def test_link_placements_are_the_forward_kinematics(arm):
    q = arm.middle()
    links = arm.link_placements(q)
    data = arm.model.createData()
    pin.forwardKinematics(arm.model, data, q)
    last = arm.model.names[arm.model.njoints - 1]
    jid = arm.model.getJointId(last)
    child = next(f for f in arm.model.frames if f.parentJoint == jid
                 and f.type == pin.FrameType.BODY)
    R, p = links[child.name]
    M = data.oMi[jid] * child.placement
    assert np.allclose(R, M.rotation) and np.allclose(p, M.translation)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)


def test_wrong_shapes_and_non_finite_states_are_refused(arm):
    with pytest.raises(ShapeError, match=f'{arm.n} entries'):
        arm.mass_matrix(np.zeros(arm.n + 1))
    with pytest.raises(ModelError, match='non-finite'):
        arm.gravity(np.full(arm.n, np.nan))


# -- URDFs that are not arms here ---------------------------------------------------------------

_LINK = '<link name="{0}"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ' \
        'ixy="0" ixz="0" iyz="0"/></inertial></link>'
_JOINT = ('<joint name="{0}" type="{1}"><parent link="{2}"/><child link="{3}"/>'
          '<axis xyz="0 0 1"/>{4}</joint>')
_LIMIT = '<limit effort="10" velocity="2" lower="-1" upper="1"/>'


def _urdf(tmp_path, joints, links=('base', 'l1', 'l2')):
    body = ''.join(_LINK.format(n) for n in links) + ''.join(
        _JOINT.format(*j) for j in joints)
    path = tmp_path / 'arm.urdf'
    path.write_text(f'<robot name="t">{body}</robot>')
    return str(path)


def test_a_small_urdf_loads(tmp_path):
    arm = load_arm(_urdf(tmp_path, [('j1', 'revolute', 'base', 'l1', _LIMIT),
                                    ('j2', 'revolute', 'l1', 'l2', _LIMIT)]))
    assert arm.n == 2 and arm.joint_names == ['j1', 'j2']


@pytest.mark.parametrize('joints, message', [
    ([('j1', 'fixed', 'base', 'l1', ''), ('j2', 'fixed', 'l1', 'l2', '')],
     'no actuated joint'),
    ([('j1', 'revolute', 'base', 'l1', _LIMIT), ('j2', 'revolute', 'l1', 'l2', _LIMIT),
      ('j3', 'revolute', 'base', 'l2', _LIMIT)], "closed loop: link 'l2' has two parent"),
    ([('j1', 'revolute', 'base', 'l1', ''), ('j2', 'revolute', 'l1', 'l2', _LIMIT)],
     "joint 'j1' has no <limit>"),
    ([('j1', 'revolute', 'base', 'l1', '<limit effort="0" velocity="2" lower="-1" '
       'upper="1"/>'), ('j2', 'revolute', 'l1', 'l2', _LIMIT)],
     "joint 'j1' has no effort limit"),
    ([('j1', 'revolute', 'base', 'l1', '<limit effort="5" velocity="2"/>'),
      ('j2', 'revolute', 'l1', 'l2', _LIMIT)], "joint 'j1' has no lower limit"),
    ([('j1', 'continuous', 'base', 'l1', _LIMIT), ('j2', 'revolute', 'l1', 'l2', _LIMIT)],
     "joint 'j1' is continuous"),
])
def test_a_urdf_that_is_not_an_arm_is_refused_in_one_line(tmp_path, joints, message):
    with pytest.raises(UrdfError, match=message) as info:
        load_arm(_urdf(tmp_path, joints))
    assert '\n' not in str(info.value)


def test_a_file_that_does_not_parse_or_is_missing_is_refused(tmp_path):
    bad = tmp_path / 'bad.urdf'
    bad.write_text('<robot name="t"><link name="a"></robot>')
    with pytest.raises(UrdfError, match='does not parse'):
        load_arm(str(bad))
    with pytest.raises(UrdfError, match='no such file'):
        load_arm(str(tmp_path / 'none.urdf'))
    with pytest.raises(UrdfError, match="no revolute or prismatic joints \\['nope'\\] to lock"):
        load_arm('ur5', locked=['nope'])
    # a fixed joint is not one to lock either (the UR5's flange is fixed)
    with pytest.raises(UrdfError, match='to lock'):
        load_arm('ur5', locked=['ee_fixed_joint'])


# -- the paper's arm as a URDF ------------------------------------------------------------------

@pytest.mark.parametrize('params', [{}, {'l1': 0.7, 'l2': 1.1, 'm1': 2.0, 'm2': 0.6, 'g': 3.0}])
def test_the_two_link_urdf_is_the_papers_arm_in_pinocchio(params):
    """The paper's M, C and g (manip_model.arm, section 5) and Pinocchio's model of
    two_link_urdf: the same arm to rounding, on random states."""
    from manip_model import TwoLinkArm
    from manip_model.urdf_arm import arm_from_urdf_text, two_link_urdf
    paper = TwoLinkArm(**{k: np.float64(v) for k, v in params.items()})  # numpy floats too
    arm = arm_from_urdf_text(two_link_urdf(paper), 'two_link', gravity=paper.g)
    assert arm.n == 2 and arm.joint_names == ['joint1', 'joint2']
    rng = np.random.default_rng(5)
    for _ in range(30):
        q, dq, ddq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2), rng.normal(size=2)
        assert np.allclose(arm.mass_matrix(q), paper.mass_matrix(q), atol=1e-12)
        assert np.allclose(arm.coriolis_matrix(q, dq), paper.coriolis_matrix(q, dq), atol=1e-12)
        assert np.allclose(arm.gravity(q), paper.gravity(q), atol=1e-12)
        assert np.allclose(arm.inverse_dynamics(q, dq, ddq),
                           paper.inverse_dynamics(q, dq, ddq), atol=1e-11)
