"""Computed-torque control (inverse dynamics with a PD outer loop) with fault compensation.

    u = M(q) (ddq_des + KD th_dot + KP th) + C(q, dq) dq + g(q) + F(dq) - N f_hat,
    th = q_des - q, th_dot = dq_des - dq

F is the model's friction (zero for the paper's arm; a learned model's otherwise). With the
model exact and f_hat = f the closed loop is th_ddot + KD th_dot + KP th = 0 per joint:
KP = 25, KD = 10 (the defaults) put both poles at -5 1/s, critically damped. A classic of robot
control (e.g. Spong, Hutchinson and Vidyasagar, Robot Modeling and Control, ch. 8).

The torque is written once, on floats, with the model's functions that compiled code can call
(manip_model.arm): the controller node, ftc-sim's compiled loop and campaigns all run this
function (PluginLaw.compiled_torque).
"""
from __future__ import annotations

import math

import numpy as np

from ftc_controller.laws import PluginLaw
from manip_model.arm import coriolis_coefficient, friction_terms, gravity_terms, mass_terms


def computed_torque(kind, p, G, corrected, D_dbar, q, dq, q_des, dq_des, ddq_des, nf):
    """(u1, u2) [N m]; G[0] = KP, G[1] = KD (GAINS' order); p the model's params; nf = N f_hat
    (zeros without compensation). kind, corrected and D_dbar are the paper's laws' (unused)."""
    th0, th1 = q_des[0] - q[0], q_des[1] - q[1]
    td0, td1 = dq_des[0] - dq[0], dq_des[1] - dq[1]
    KP, KD = G[0], G[1]
    a0 = ddq_des[0] + KD[0, 0] * td0 + KD[0, 1] * td1 + KP[0, 0] * th0 + KP[0, 1] * th1
    a1 = ddq_des[1] + KD[1, 0] * td0 + KD[1, 1] * td1 + KP[1, 0] * th0 + KP[1, 1] * th1
    m11, m12, m22 = mass_terms(p, math.cos(q[1]))
    h = coriolis_coefficient(p, math.sin(q[1]))
    # C(q, dq) dq with C = [[-h dq2, -h (dq1 + dq2)], [h dq1, 0]]
    c0 = -h * dq[1] * dq[0] - h * (dq[0] + dq[1]) * dq[1]
    c1 = h * dq[0] * dq[0]
    g0, g1 = gravity_terms(p, q[0], q[1])
    f0, f1 = friction_terms(p, dq[0], dq[1])
    return (m11 * a0 + m12 * a1 + c0 + g0 + f0 - nf[0],
            m12 * a0 + m22 * a1 + c1 + g1 + f1 - nf[1])


class ComputedTorque(PluginLaw):
    """u = M(q) (ddq_des + KD th_dot + KP th) + C(q, dq) dq + g(q) + F(dq) - N f_hat."""

    GAINS = {'KP': [25.0, 25.0], 'KD': [10.0, 10.0]}
    compiled_torque = computed_torque


class RaisingLaw(PluginLaw):
    """A law that raises at every tick: what a buggy plugin does to the loop (the tests show
    it is contained: no command, the reason said, no node dies). Written in Python
    (law_torque), so the compiled loop does not run it and says why."""

    GAINS = {'KP': [10.0, 10.0]}

    def law_torque(self, q, dq, q_des, dq_des, ddq_des, f_hat) -> np.ndarray:
        raise RuntimeError('this example law always fails')


def failing_torque(kind, p, G, corrected, D_dbar, q, dq, q_des, dq_des, ddq_des, nf):
    """PD with gravity compensation (diagonal gains) until q1 leaves 0.5 rad, then a raise
    at every tick."""
    if abs(q[0]) > 0.5:
        raise ValueError('this example compiled law fails beyond 0.5 rad')
    g0, g1 = gravity_terms(p, q[0], q[1])
    return (G[0][0, 0] * (q_des[0] - q[0]) + G[1][0, 0] * (dq_des[0] - dq[0]) + g0 - nf[0],
            G[0][1, 1] * (q_des[1] - q[1]) + G[1][1, 1] * (dq_des[1] - dq[1]) + g1 - nf[1])


class FailingCompiledLaw(PluginLaw):
    """A compiled law that fails mid-run (beyond q1 = 0.5 rad): the nodes and the interpreted
    loop give no command at those ticks and say why; ftc-sim's compiled loop hands the run
    to the interpreted one (the tests show both)."""

    GAINS = {'KP': [25.0, 25.0], 'KD': [10.0, 10.0]}
    compiled_torque = failing_torque
