"""The trajectory helpers of manip_model.trajectory."""
from __future__ import annotations

import numpy as np

from manip_model import SinusoidalTrajectory


def test_rejoined_trajectory_starts_at_the_offset_and_fades_into_the_base():
    from manip_model import RejoinedTrajectory
    base = SinusoidalTrajectory()
    e0, de0, t0, T = (2.3, -1.2), (-1.5, 0.4), 12.0, 2.0
    r = RejoinedTrajectory(base, t0, e0, de0, T)
    q, dq, ddq = r.sample(t0)
    qb, dqb, ddqb = base.sample(t0)
    assert np.allclose(q - qb, e0) and np.allclose(dq - dqb, de0) and np.allclose(ddq, ddqb)
    for t in (t0 + T, t0 + T + 0.3, t0 + 100.0):
        assert all(np.allclose(a, b) for a, b in zip(r.sample(t), base.sample(t)))
    # the derivatives are those of the position (central differences), inside the window
    h = 1e-5
    for t in np.linspace(t0 + 0.01, t0 + T - 0.01, 17):
        q, dq, ddq = r.sample(t)
        qp, dqp, _ = r.sample(t + h)
        qm, dqm, _ = r.sample(t - h)
        assert np.allclose((qp - qm) / (2 * h), dq, atol=1e-6)
        assert np.allclose((dqp - dqm) / (2 * h), ddq, atol=1e-5)
    # continuous where the offset ends
    assert all(np.allclose(a, b, atol=1e-6) for a, b in zip(r.sample(t0 + T - 1e-7),
                                                           base.sample(t0 + T - 1e-7)))


def test_the_compiled_sinusoid_is_the_formula_and_many_samples_are_single_ones():
    from manip_model import SinusoidalTrajectory
    traj = SinusoidalTrajectory((1.5, -0.7), (0.9, 2.3), (0.1, -1.0))
    ts = np.linspace(-3.0, 40.0, 257)
    a, w, ph = (np.array(v) for v in ((1.5, -0.7), (0.9, 2.3), (0.1, -1.0)))
    many = traj.sample_many(ts)
    for i, t in enumerate(ts):
        one = traj.sample(t)
        arg = w * t + ph
        expected = (a * np.sin(arg), a * w * np.cos(arg), -a * w * w * np.sin(arg))
        for k in range(3):
            assert np.array_equal(many[k][i], one[k])
            assert np.allclose(one[k], expected[k], rtol=1e-13, atol=1e-13)
