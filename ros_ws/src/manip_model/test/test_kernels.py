"""One implementation of eq. (1) and of the RK4 step: the compiled kernels are compiled from the
plain scalar functions, agree with them to round-off, and their disk cache follows an edit of
those functions' sources."""
from __future__ import annotations

import inspect
import json
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from manip_model import TwoLinkArm, forward_dynamics_scalar, kernels, rk4_arm_step, rk4_step
from manip_model import arm as arm_module
from manip_model import integrators

ARMS = [TwoLinkArm(), TwoLinkArm(l1=0.7, l2=1.3, m1=2.1, m2=0.45, g=9.7)]
RNG = np.random.default_rng(20261213)


def _states(n):
    return zip(RNG.uniform(-7.0, 7.0, (n, 2)), RNG.uniform(-6.0, 6.0, (n, 2)),
               RNG.normal(0.0, 30.0, (n, 3, 2)))


def test_kernels_are_compiled_from_the_plain_functions():
    assert kernels.accel_jit.py_func is arm_module.forward_dynamics_scalar
    assert kernels.rk4_scalar_jit.py_func is integrators.rk4_arm_step_scalar
    assert integrators.forward_dynamics_scalar is arm_module.forward_dynamics_scalar
    for kernel, name in ((kernels.rk4_step_jit, 'rk4_arm_step_scalar'),
                         (kernels.rk4_hold_jit, 'rk4_arm_hold_scalar')):
        assert name in kernel.py_func.__code__.co_names
        assert kernel.py_func.__globals__[name] is getattr(integrators, name)
    assert 'rk4_arm_step_scalar' in integrators.rk4_arm_hold_scalar.__code__.co_names
    # and kernels.py holds no copy of an equation: no trigonometry, no mass matrix
    source = inspect.getsource(kernels)
    assert not re.search(r'\b(sin|cos)\(|m11|det\b', source)


@pytest.mark.parametrize('arm', ARMS)
def test_compiled_forward_dynamics_equals_plain_to_round_off(arm):
    p = kernels.arm_params(arm)
    for q, dq, taus in _states(200):
        args = (q[0], q[1], dq[0], dq[1], taus[0][0], taus[0][1])
        plain = np.array(forward_dynamics_scalar(arm.params, *args))
        assert np.allclose(kernels.accel_jit(p, *args), plain, rtol=1e-13, atol=1e-12)
        assert np.array_equal(arm.forward_dynamics(q, dq, taus[0]), plain)


@pytest.mark.parametrize('arm', ARMS)
def test_compiled_rk4_kernels_equal_plain_step_to_round_off(arm):
    p = kernels.arm_params(arm)
    h = 1e-3
    for q, dq, (tau0, tau_mid, tau1) in _states(100):
        x = np.concatenate([q, dq])
        plain = rk4_arm_step(arm, x, tau0, tau_mid, tau1, h)
        assert np.allclose(kernels.rk4_step_jit(p, x, tau0, tau_mid, tau1, h), plain,
                           rtol=1e-13, atol=1e-12)
        assert np.allclose(kernels.rk4_scalar_jit(p, *x, *tau0, *tau_mid, *tau1, h), plain,
                           rtol=1e-13, atol=1e-12)
        held = x
        for _ in range(7):
            held = rk4_arm_step(arm, held, tau0, tau0, tau0, 2e-4)
        assert np.allclose(kernels.rk4_hold_jit(p, x, tau0, 2e-4, 7), held, rtol=1e-13,
                           atol=1e-12)


def test_scalar_rk4_step_is_classical_rk4_of_eq_1():
    # the generic ndarray RK4 on x' = (dq, ddq(x, tau(t))) with the stage torques as a signal
    arm = ARMS[1]
    h, t0 = 1e-2, 3.0
    for q, dq, (tau0, tau_mid, tau1) in _states(50):
        stage = {t0: tau0, t0 + 0.5 * h: tau_mid, t0 + h: tau1}
        x = np.concatenate([q, dq])
        expected = rk4_step(lambda t, y: np.concatenate(
            [y[2:], arm.forward_dynamics(y[:2], y[2:], stage[t])]), t0, x, h)
        assert np.allclose(rk4_arm_step(arm, x, tau0, tau_mid, tau1, h), expected,
                           rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize('arm', ARMS)
def test_public_mass_and_coriolis_terms_are_the_matrices(arm):
    q2 = RNG.uniform(-7.0, 7.0, 50)
    m11, m12, m22 = arm.mass_terms(np.cos(q2))  # ndarray in, ndarrays out
    for k, c in enumerate(q2):
        q = np.array([0.3, c])
        M = arm.mass_matrix(q)
        assert (M[0, 0], M[0, 1], M[1, 0], M[1, 1]) == (m11[k], m12[k], m12[k], m22)
        assert np.array_equal(arm.mass_matrix_from_cos(np.cos(c)), M)
        dq = RNG.uniform(-5.0, 5.0, 2)
        assert np.array_equal(arm.coriolis_matrix_from_sin(np.sin(c), dq),
                              arm.coriolis_matrix(q, dq))
    assert arm.params == (arm.l1, arm.l2, arm.m1, arm.m2, arm.g, *arm.viscous, *arm.coulomb,
                          arm.coulomb_velocity)
    assert np.array_equal(kernels.arm_params(arm), np.array(arm.params))


_PROBE = """
import json
import numpy as np
from manip_model import TwoLinkArm, kernels, rk4_arm_step
arm = TwoLinkArm()
p = kernels.arm_params(arm)
x, tau = np.array([0.1, 0.2, 0.3, 0.4]), np.array([1.0, -2.0])
held = kernels.rk4_hold_jit(p, x, tau, 1e-3, 5)
stepped = kernels.rk4_step_jit(p, x, tau, tau, tau, 1e-3)
plain = x
for _ in range(5):
    plain = rk4_arm_step(arm, plain, tau, tau, tau, 1e-3)
k = (kernels.rk4_hold_jit, kernels.rk4_step_jit)
print(json.dumps({'held': held.tolist(), 'stepped': stepped.tolist(), 'plain': plain.tolist(),
                  'first': rk4_arm_step(arm, x, tau, tau, tau, 1e-3).tolist(),
                  'hits': sum(sum(d.stats.cache_hits.values()) for d in k),
                  'misses': sum(sum(d.stats.cache_misses.values()) for d in k)}))
"""


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get('NUMBA_DISABLE_JIT', '0') != '0', reason='numba JIT disabled')
def test_disk_cache_is_reused_and_follows_an_edit_of_the_equations(tmp_path):
    # numba keys a cache entry on the file defining the kernel (kernels.py); the kernels also
    # carry a hash of arm.py and integrators.py, so an edit of eq. (1) there recompiles them.
    package = os.path.dirname(arm_module.__file__)
    shutil.copytree(package, tmp_path / 'manip_model',
                    ignore=shutil.ignore_patterns('__pycache__'))
    env = {k: v for k, v in os.environ.items() if k != 'NUMBA_CACHE_DIR'}
    env['PYTHONPATH'] = str(tmp_path)

    def run():
        out = subprocess.run([sys.executable, '-c', _PROBE], env=env, cwd=tmp_path,
                             capture_output=True, text=True, check=True, timeout=300)
        return json.loads(out.stdout.strip().splitlines()[-1])

    first, second = run(), run()
    assert (first['misses'], first['hits']) == (2, 0)
    assert (second['misses'], second['hits']) == (0, 2)
    assert second['held'] == first['held'] and second['stepped'] == first['stepped']
    assert np.allclose(first['held'], first['plain'], rtol=1e-13, atol=1e-12)

    arm_py = tmp_path / 'manip_model' / 'arm.py'
    text = arm_py.read_text()
    line = '    g2 = m2 * l2 * g * math.cos(q1 + q2)\n'
    assert text.count(line) == 1
    arm_py.write_text(text.replace(line, line.replace('g *', '0.5 * g *')))
    edited = run()
    assert (edited['misses'], edited['hits']) == (2, 0)
    assert not np.allclose(edited['held'], first['held'])
    assert np.allclose(edited['held'], edited['plain'], rtol=1e-13, atol=1e-12)
    assert np.allclose(edited['stepped'], edited['first'], rtol=1e-13, atol=1e-12)
