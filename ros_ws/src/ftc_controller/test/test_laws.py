"""The control laws of section 4 along simulated trajectories (f_hat = f, d = 0, no delay)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftc_controller.laws import PDSMC, PDCompensation, gain_matrix, make_law
from manip_model import (ModelError, ParameterError, ShapeError, SinusoidalTrajectory,
                         TwoLinkArm)
from manip_model.arm import gravity_terms
from manip_plant.faults import fault_case
from manip_plant.plant import PlantSimulator

TRAJ = SinusoidalTrajectory()
FAULT = fault_case(1, time_shift=-29.0)  # 13.5 N m on [1, 31] s


def _closed_loop(law, seconds: float, fault=FAULT):
    """Zero-latency loop: the law acts on the current state with f_hat = f, held 1 ms."""
    plant = PlantSimulator(fault=fault, command_timeout=1e9)
    rows = []
    for _ in range(int(seconds * plant.physics_rate)):
        t = plant.t
        x = plant.x.copy()
        desired = TRAJ.sample(t)
        f = fault(t)
        u = law.torque(x[:2], x[2:], desired, f)
        plant.set_command(u)
        rows.append((t, x, desired, f, u))
        plant.step()
    return rows


def test_pdsmc_sliding_variable_decays_as_exp_minus_ks_t():
    law = PDSMC()
    rows = _closed_loop(law, 3.0)
    t = np.array([r[0] for r in rows])
    s = np.array([law.sliding_surface(r[1][:2], r[1][2:], r[2]) for r in rows])
    ks = np.diag(law.Ks)
    expected = s[0] * np.exp(-np.outer(t, ks))
    # The command is held for h = 1 ms between updates (ZOH), so s follows the exponential
    # only to O(h): 1.5e-2 of |s(0)| over 3 s (measured worst 7.5e-3), through the fault
    # onset at t = 1 s too. Halving h halves it (the law itself is exact).
    assert np.max(np.abs(s - expected)) < 1.5e-2 * np.max(np.abs(s[0]))
    assert np.all(np.abs(s[-1]) < 1e-3 * np.abs(s[0]))


def test_pdsmc_s_is_eq_28():
    law = PDSMC()
    q, dq = np.array([0.3, -0.2]), np.array([0.5, 1.0])
    desired = TRAJ.sample(2.0)
    z1 = desired[0] - q
    z1_dot = desired[1] - dq
    z2 = z1_dot + law.c @ z1
    assert np.allclose(law.sliding_surface(q, dq, desired),
                       law.KP @ z1 + law.KD @ z1_dot + z2)


@pytest.mark.parametrize('feedforward', ['corrected'])
def test_pd_comp_closed_loop_is_eq_23_up_to_the_gravity_mismatch(feedforward):
    # With u of (22), f_hat = f, d = 0: M th'' + C th' + KP th + KD th' + Kk tanh(th')
    # = g(q) - g(q_des), which (23) leaves out. Exact at each instant the law is evaluated.
    arm = TwoLinkArm()
    law = PDCompensation(feedforward=feedforward)
    rows = _closed_loop(law, 5.0)
    worst, gap = 0.0, 0.0
    for t, x, (q_des, dq_des, ddq_des), f, u in rows[::50]:
        q, dq = x[:2], x[2:]
        ddq = arm.forward_dynamics(q, dq, u + law.N @ f)
        th, th_dot, th_ddot = q_des - q, dq_des - dq, ddq_des - ddq
        lhs = (arm.mass_matrix(q) @ th_ddot + arm.coriolis_matrix(q, dq) @ th_dot
               + law.KP @ th + law.KD @ th_dot + law.Kk @ np.tanh(th_dot))
        residual = lhs - (arm.gravity(q) - arm.gravity(q_des))
        worst = max(worst, np.max(np.abs(residual)))
        gap = max(gap, np.max(np.abs(arm.gravity(q) - arm.gravity(q_des))))
    assert worst < 1e-9
    assert gap > 1e-3  # (23) itself is not exact while th != 0


@pytest.mark.parametrize('kind', ['pd_comp', 'pdsmc'])
def test_tracking_error_converges_with_fault_compensated(kind):
    rows = _closed_loop(make_law(kind), 20.0)
    e = np.array([r[2][0] - r[1][:2] for r in rows])
    early = np.sqrt(np.mean(e[:500] ** 2))
    late = np.sqrt(np.mean(e[-5000:] ** 2))
    assert late < 0.05 * early and late < 5e-3


def test_without_fault_compensation_the_fault_shows():
    with_comp = _closed_loop(make_law('pd_comp'), 10.0)
    without = _closed_loop(make_law('pd_comp', compensate_fault=False), 10.0)
    e_with = np.mean([np.abs(r[2][0] - r[1][:2]).max() for r in with_comp[-3000:]])
    e_without = np.mean([np.abs(r[2][0] - r[1][:2]).max() for r in without[-3000:]])
    assert e_without > 5 * e_with


def test_printed_feedforward_differs_and_still_tracks_worse():
    rows_c = _closed_loop(make_law('pd_comp', feedforward='corrected'), 10.0)
    rows_p = _closed_loop(make_law('pd_comp', feedforward='printed'), 10.0)
    rms = [np.sqrt(np.mean([(r[2][0] - r[1][:2]) ** 2 for r in rows[-5000:]]))
           for rows in (rows_c, rows_p)]
    assert rms[1] > rms[0]


def test_invalid_gains_and_shapes_raise():
    with pytest.raises(ParameterError, match='positive definite'):
        PDCompensation(KP=[30.0, -1.0])
    with pytest.raises(ParameterError, match='symmetric'):
        PDSMC(Ks=[[3.0, 1.0], [0.0, 5.0]])
    with pytest.raises(ShapeError):
        gain_matrix(np.ones(3), 'KP')
    with pytest.raises(ParameterError, match='no gains'):
        make_law('pdsmc', gains={'Kk': 1.0})
    with pytest.raises(ParameterError):
        make_law('lqr')
    law = PDSMC()
    with pytest.raises(ShapeError):
        law.torque(np.zeros(3), np.zeros(2), TRAJ.sample(0.0), np.zeros(1))
    with pytest.raises(ShapeError):
        law.torque(np.zeros(2), np.zeros(2), TRAJ.sample(0.0), np.zeros(2))
    with pytest.raises(ValueError):
        law.torque(np.array([np.nan, 0.0]), np.zeros(2), TRAJ.sample(0.0), np.zeros(1))


def test_unchecked_path_equals_checked():
    for law in (PDSMC(), PDCompensation(), PDCompensation(feedforward='printed')):
        q, dq = np.array([0.4, -1.1]), np.array([0.2, 0.9])
        d = TRAJ.sample(3.3)
        f = np.array([4.0])
        assert np.allclose(law.torque(q, dq, d, f), law.torque_unchecked(q, dq, d, f),
                           rtol=0, atol=1e-12)


@pytest.mark.parametrize('kind', ['pd_comp', 'pdsmc'])
def test_on_the_desired_trajectory_both_laws_are_the_arms_inverse_dynamics(kind):
    # q = q_des, dq = dq_des, f_hat = 0: both (22) and (32) reduce to M ddq_des + C dq + g,
    # eq. (1) of the arm the law was given (here not the default one).
    arm = TwoLinkArm(l1=0.7, l2=1.3, m1=2.1, m2=0.45, g=9.7)
    law = make_law(kind, arm=arm)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q, dq, ddq = rng.uniform(-3.0, 3.0, (3, 2))
        u = law.torque(q, dq, (q, dq, ddq), np.zeros(1))
        assert np.allclose(u, arm.inverse_dynamics(q, dq, ddq), rtol=1e-12, atol=1e-12)


def _spd(rng):
    a = rng.normal(size=(2, 2))
    return a @ a.T + 0.5 * np.eye(2)


@pytest.mark.parametrize('seed', range(20))
def test_the_compiled_laws_are_the_printed_equations(seed):
    """Random full SPD gains, states, desired samples and estimates: the compiled law equals
    eqs. (22) and (27)-(32) written with TwoLinkArm's matrices (M, C, g of eq. (1))."""
    rng = np.random.default_rng(seed)
    arm, N = TwoLinkArm(l1=1.3, m2=0.7), np.array([[1.0, 0.5], [0.2, 1.0]])
    q, dq = rng.normal(size=2) * 2, rng.normal(size=2) * 3
    qd, dqd, ddqd = (rng.normal(size=2) for _ in range(3))
    f, D_dbar = rng.normal(size=2) * 5, rng.normal(size=2)
    M, C = arm.mass_matrix(q), arm.coriolis_matrix(q, dq)
    th, th_dot = qd - q, dqd - dq
    KP, KD, Kk, c, Ks = (_spd(rng) for _ in range(5))
    for ff in ('corrected', 'printed'):
        law = make_law('pd_comp', arm, N, {'KP': KP, 'KD': KD, 'Kk': Kk}, ff, D_dbar=D_dbar)
        a_ff = ddqd if ff == 'corrected' else dqd
        expected = (M @ a_ff + C @ dqd + KP @ th + KD @ th_dot - D_dbar + arm.gravity(qd)
                    - N @ f + Kk @ np.tanh(th_dot))
        assert np.allclose(law.torque(q, dq, (qd, dqd, ddqd), f), expected, rtol=1e-12,
                           atol=1e-10)
    law = make_law('pdsmc', arm, N, {'KP': KP, 'KD': KD, 'c': c, 'Ks': Ks}, D_dbar=D_dbar,
                   compensate_fault=False)
    s = KP @ th + KD @ th_dot + th_dot + c @ th
    v = np.linalg.solve(KD + np.eye(2), (KP + c) @ th_dot + Ks @ s) + ddqd
    expected = M @ v - D_dbar + C @ dq + arm.gravity(q)
    assert np.allclose(law.torque(q, dq, (qd, dqd, ddqd), f), expected, rtol=1e-12,
                       atol=1e-10)


# -- a plugin law's compiled torque (PluginLaw.compiled_torque) ------------------------------

def _inverse_dynamics_pd(kind, p, G, corrected, D_dbar, q, dq, q_des, dq_des, ddq_des, nf):
    """A PD law on floats: KP th + KD th_dot + g(q) - N f_hat (manip_model.arm's gravity)."""
    g0, g1 = gravity_terms(p, q[0], q[1])
    th0, th1 = q_des[0] - q[0], q_des[1] - q[1]
    td0, td1 = dq_des[0] - dq[0], dq_des[1] - dq[1]
    return (G[0][0, 0] * th0 + G[0][0, 1] * th1 + G[1][0, 0] * td0 + G[1][0, 1] * td1
            + g0 - nf[0],
            G[0][1, 0] * th0 + G[0][1, 1] * th1 + G[1][1, 0] * td0 + G[1][1, 1] * td1
            + g1 - nf[1])


def _untypable(kind, p, G, corrected, D_dbar, q, dq, q_des, dq_des, ddq_des, nf):
    return {'u': q}  # a dict of arrays: no numba type


def _divides(kind, p, G, corrected, D_dbar, q, dq, q_des, dq_des, ddq_des, nf):
    return 1.0 / (q[0] - 1.0), 0.0  # a ZeroDivisionError at q1 = 1 rad


def _plugin(fn, gains=None):
    from ftc_controller.laws import PluginLaw
    return type('Law', (PluginLaw,), {'GAINS': gains or {'KP': [9.0, 4.0], 'KD': [6.0, 4.0]},
                                      'compiled_torque': fn})


def test_a_plugins_compiled_torque_is_its_equation_and_follows_a_learned_model():
    law = _plugin(_inverse_dynamics_pd)(N=np.array([[1.0], [0.5]]))
    assert law.kind is not None  # the compiled loop runs it
    rng = np.random.default_rng(3)
    for arm in (TwoLinkArm(), TwoLinkArm(m2=5.0, viscous=(0.3, 0.1))):
        law.set_arm(arm)
        for _ in range(20):
            q, dq, qd, dqd, ddqd = (rng.normal(size=2) for _ in range(5))
            f = rng.normal(size=1)
            u = law.torque(q, dq, (qd, dqd, ddqd), f)
            ref = law.KP @ (qd - q) + law.KD @ (dqd - dq) + arm.gravity(q) - law.N @ f
            assert np.allclose(u, ref, rtol=1e-13, atol=1e-12)
    off = _plugin(_inverse_dynamics_pd)(compensate_fault=False)
    u_on = _plugin(_inverse_dynamics_pd)().torque(np.ones(2), np.zeros(2),
                                                  (np.zeros(2),) * 3, np.array([3.0]))
    u_off = off.torque(np.ones(2), np.zeros(2), (np.zeros(2),) * 3, np.array([3.0]))
    assert np.allclose(u_off - u_on, [3.0, 3.0])


def test_a_compiled_torque_that_does_not_compile_or_raises_is_refused_or_contained():
    with pytest.raises(ParameterError, match='compiled_torque does not compile'):
        _plugin(_untypable)()
    with pytest.raises(ParameterError, match='at most 5 gains'):
        _plugin(_inverse_dynamics_pd, {f'K{i}': 1.0 for i in range(6)})()
    law = _plugin(_divides)()  # fine at the zero state it is tried on at construction
    assert law.torque(np.zeros(2), np.zeros(2), (np.zeros(2),) * 3, np.zeros(1))[0] == -1.0
    # a tick's failure: a ModelError naming the law and the error (the tick gives no command)
    with pytest.raises(ModelError, match='the law Law raised ZeroDivisionError'):
        law.torque(np.array([1.0, 0.0]), np.zeros(2), (np.zeros(2),) * 3, np.zeros(1))


def test_a_compiled_torque_loaded_from_the_cache_beside_the_papers_laws():
    """numba names a cached kernel's code and environment by the function's name: the
    plugin's kernel (a copy of torque_jit) must not be confused with torque_jit's when both
    come from the cache in one process (run twice: the second loads both)."""
    code = ('import sys, numpy as np\nsys.path.insert(0, sys.argv[1])\n'
            'from test_laws import _inverse_dynamics_pd, _plugin\n'
            'from ftc_controller.laws import PDSMC\n'
            'x = (np.array([0.3, -0.2]), np.array([0.1, 0.4]),\n'
            '     (np.array([0.5, 0.1]), np.zeros(2), np.zeros(2)), np.array([2.0]))\n'
            'a = PDSMC().torque(*x)\nlaw = _plugin(_inverse_dynamics_pd)()\nb = law.torque(*x)\n'
            'q, dq, (qd, dqd, _), f = x\n'
            'ref = law.KP @ (qd - q) + law.KD @ (dqd - dq) + law.arm.gravity(q) - law.N @ f\n'
            'assert np.allclose(b, ref, rtol=1e-13), (b, ref)\n'
            'assert np.array_equal(a, PDSMC().torque(*x))\n'
            'print("ok", sum(law._torque_jit.stats.cache_hits.values()))\n')
    here = str(Path(__file__).resolve().parent)
    hits = []
    for _ in range(2):
        r = subprocess.run([sys.executable, '-c', code, here], capture_output=True, text=True,
                           timeout=120)
        assert r.returncode == 0 and r.stdout.startswith('ok'), r.stdout + r.stderr[-2000:]
        hits.append(int(r.stdout.split()[1]))
    assert hits[1] == 1, hits  # the second process loaded the plugin's kernel from the cache


def test_a_compiled_torque_the_cache_cannot_key_is_refused():
    """A lambda or a closure: numba's cache keys a kernel on source, which does not hold what
    they capture (two of them would load each other's code), so they are refused."""
    def make(c):
        def law(kind, p, G, corrected, D_dbar, q, dq, q_des, dq_des, ddq_des, nf):
            return c, c
        return law
    with pytest.raises(ParameterError, match='a closure or defined inside a function'):
        _plugin(make(1.0))()
    with pytest.raises(ParameterError, match='is a lambda'):
        _plugin(lambda *args: (0.0, 0.0))()
