"""Fault and disturbance profiles of section 5.1 and the plant simulator (no ROS)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from manip_model import ParameterError, TwoLinkArm, rk4_step
from manip_plant.faults import BoundedDisturbance, RampFault, fault_case
from manip_plant.plant import PlantSimulator, command_error


def test_case1_constant_on_its_interval():
    f = fault_case(1)
    assert f(29.999)[0] == 0.0 and f(30.0)[0] == 13.5 and f(59.999)[0] == 13.5
    # closed on the left, open on the right: the value at an instant is the one acting after
    assert f(60.0)[0] == 0.0 and f(60.001)[0] == 0.0


def test_case2_slow_sine():
    f = fault_case(2)
    assert f(24.9)[0] == 0.0 and f(75.1)[0] == 0.0
    t = 40.0
    assert math.isclose(f(t)[0], 13.5 * math.sin(0.5 * t))


def test_case3_printed_and_triangle_forms():
    printed, tri = fault_case(3, 'printed'), fault_case(3, 'triangle')
    assert math.isclose(printed(49.999)[0], 0.7 * 29.999)
    # the printed form jumps from 21 to 3 at t = 50 and ends from -18 to 0 at t = 80
    assert math.isclose(printed(50.0)[0], 3.0)
    assert math.isclose(printed(79.999)[0], -18.0 + 0.7e-3) and printed(80.0)[0] == 0.0
    # the triangle is continuous at the peak and returns to 0 at t = 80
    assert math.isclose(tri(50.0)[0], 21.0) and math.isclose(tri(80.0)[0], 0.0, abs_tol=1e-12)
    ts = np.linspace(20.0, 80.0, 6001)
    vals = np.array([tri(t)[0] for t in ts])
    assert np.max(np.abs(np.diff(vals))) < 0.7 * 0.01 + 1e-9
    with pytest.raises(ParameterError):
        RampFault(form='other')
    with pytest.raises(ParameterError):
        fault_case(4)


def test_fault_scale_and_shift():
    f = fault_case(1, scale=2.0, time_shift=5.0)
    assert f(34.0)[0] == 0.0 and f(35.0)[0] == 27.0


def test_bounded_disturbance_respects_bound():
    d = BoundedDisturbance(bound=2.5, seed=3)
    norms = [np.linalg.norm(d(t)) for t in np.linspace(0, 100, 10001)]
    assert max(norms) <= 2.5 + 1e-12 and max(norms) > 1.0
    assert np.allclose(BoundedDisturbance(2.5, seed=3)(1.7), d(1.7))


def test_command_validation():
    assert command_error([1.0, 2.0]) is None
    assert 'length' in command_error([1.0])
    assert 'non-finite' in command_error([1.0, math.inf])
    assert command_error([1e4, -1e4], limit=1e4) is None
    assert 'command_limit' in command_error([1.0, -1e12], limit=1e4)


def test_simulator_matches_generic_rk4_with_fault():
    arm = TwoLinkArm()
    fault = fault_case(3)
    sim = PlantSimulator(arm=arm, fault=fault, x0=np.array([0.1, 0.2, 0.0, 0.0]))
    sim.counters.steps = 20_000  # start at t = 20 s, inside the ramp
    x = sim.x.copy()
    tau = np.array([12.0, 4.0])
    N = np.ones((2, 1))
    for _ in range(500):
        t = sim.t
        sim.set_command(tau)
        sim.step()
        x = rk4_step(lambda s, y: np.concatenate(
            [y[2:], arm.forward_dynamics(y[:2], y[2:], tau + N @ fault(s))]), t, x, sim.h)
    assert np.allclose(sim.x, x, atol=1e-12)


def test_simulator_rejects_bad_command_and_keeps_last():
    sim = PlantSimulator()
    assert sim.set_command([1.0, 2.0]) is None
    assert sim.set_command([float('nan'), 0.0]) is not None
    assert sim.set_command([1.0, 2.0, 3.0]) is not None
    assert sim.step().tolist() == [1.0, 2.0]
    assert sim.counters.commands_rejected == 2 and sim.counters.commands_accepted == 1


def test_saturation_and_timeout_policy():
    sim = PlantSimulator(effort_limit=10.0, command_timeout=0.01,
                         x0=np.array([0.3, 0.2, 1.0, -1.0]))
    sim.set_command([50.0, -50.0])
    assert sim.step().tolist() == [10.0, -10.0]
    assert sim.counters.saturated_steps == 1
    for _ in range(10):
        sim.step()
    assert not sim.in_timeout
    x = sim.x.copy()
    applied = sim.step()  # 11 ms after the command: stale
    assert sim.in_timeout
    expected = np.clip(sim.arm.gravity(x[:2]) - 5.0 * x[2:], -10.0, 10.0)
    assert np.allclose(applied, expected)


def test_gravity_damping_policy_brings_arm_to_rest():
    sim = PlantSimulator(x0=np.array([0.5, -0.4, 2.0, -3.0]))
    for _ in range(10_000):
        sim.step()
    assert np.linalg.norm(sim.x[2:]) < 1e-3  # velocity damped, position held


def test_hold_position_policy_holds_the_arm_against_a_constant_fault():
    # 13.5 N m on both joints from t = 0; commands stop at t = 0.1 s with the arm moving
    fault = fault_case(1, time_shift=-30.0)
    sims = {p: PlantSimulator(fault=fault, timeout_policy=p, timeout_damping=20.0,
                              x0=np.array([0.5, -0.4, 0.0, 0.0]))
            for p in ('hold_position', 'gravity_damping')}
    for sim in sims.values():
        sim.set_command(list(sim.arm.gravity(sim.x[:2]) + 5.0))
        for _ in range(100):
            sim.step()
        q_hold = sim.x[:2].copy()
        for _ in range(5000):
            sim.step()
        assert sim.in_timeout and np.allclose(sim.q_hold, q_hold, atol=0.01)  # 1 ms later
    hold, drift = sims['hold_position'], sims['gravity_damping']
    # the static offset the stiffness allows: |N f| / K = 0.135 rad per joint, at rest
    assert np.all(np.abs(hold.x[:2] - hold.q_hold) <= 13.5 / 100.0 + 0.01)
    assert np.linalg.norm(hold.x[2:]) < 1e-2
    # without stiffness the fault pushes the arm on at up to |N f| / damping
    assert np.max(np.abs(drift.x[:2] - drift.q_hold)) > 1.0


def test_invalid_parameters_rejected():
    with pytest.raises(ParameterError):
        PlantSimulator(physics_rate=0.0)
    with pytest.raises(ParameterError):
        PlantSimulator(N=np.ones((2, 2)))
    with pytest.raises(ParameterError):
        PlantSimulator(timeout_policy='float')
