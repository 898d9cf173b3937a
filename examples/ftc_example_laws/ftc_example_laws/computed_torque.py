"""Computed-torque control (inverse dynamics with a PD outer loop) with fault compensation.

    u = M(q) (ddq_des + KD th_dot + KP th) + C(q, dq) dq + g(q) - N f_hat,
    th = q_des - q, th_dot = dq_des - dq

With the model exact and f_hat = f the closed loop is th_ddot + KD th_dot + KP th = 0 per joint:
KP = 25, KD = 10 (the defaults) put both poles at -5 1/s, critically damped. A classic of robot
control (e.g. Spong, Hutchinson and Vidyasagar, Robot Modeling and Control, ch. 8).
"""
from __future__ import annotations

import numpy as np

from ftc_controller.laws import PluginLaw


class ComputedTorque(PluginLaw):
    """u = M(q) (ddq_des + KD th_dot + KP th) + C(q, dq) dq + g(q) - N f_hat."""

    GAINS = {'KP': [25.0, 25.0], 'KD': [10.0, 10.0]}

    def law_torque(self, q, dq, q_des, dq_des, ddq_des, f_hat) -> np.ndarray:
        arm = self.arm
        th, th_dot = q_des - q, dq_des - dq
        a = ddq_des + self.KD @ th_dot + self.KP @ th
        return (arm.mass_matrix(q) @ a + arm.coriolis_matrix(q, dq) @ dq + arm.gravity(q)
                - self.fault_term(f_hat))


class RaisingLaw(PluginLaw):
    """A law that raises at every tick: what a buggy plugin does to the loop (the tests show
    it is contained: no command, the reason said, no node dies)."""

    GAINS = {'KP': [10.0, 10.0]}

    def law_torque(self, q, dq, q_des, dq_des, ddq_des, f_hat) -> np.ndarray:
        raise RuntimeError('this example law always fails')
