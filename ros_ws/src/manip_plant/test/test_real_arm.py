"""The real arm the plant simulates beyond the model: a payload taken at a time, joint
friction (manip_model.arm.friction_terms), and the joint sensors (manip_plant.sensors)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from manip_model import ParameterError, TwoLinkArm
from manip_plant.plant import PlantSimulator
from manip_plant.sensors import JointSensors


def _run(sim: PlantSimulator, steps: int, tau=(0.0, 0.0)) -> list[float]:
    energies = []
    for _ in range(steps):
        sim.set_command(np.array(tau))
        sim.step()
        energies.append(sim.arm.energy(sim.x[:2], sim.x[2:]))
    return energies


def test_a_payload_is_taken_at_its_step_and_changes_the_dynamics_from_there():
    x0 = np.array([0.3, -0.2, 0.0, 0.0])
    plain = PlantSimulator(x0=x0, command_timeout=1e9)
    loaded = PlantSimulator(x0=x0, command_timeout=1e9, payload_mass=0.5, payload_time=0.1)
    _run(plain, 100)
    _run(loaded, 100)
    assert np.array_equal(plain.x, loaded.x) and loaded.arm.m2 == 1.0  # not yet (steps 0-99)
    _run(loaded, 200)
    # from step 100 on it is the heavier arm: the same as one started there with m2 = 1.5
    heavy = PlantSimulator(arm=TwoLinkArm(m2=1.5), x0=plain.x, command_timeout=1e9)
    _run(heavy, 200)
    assert loaded.arm.m2 == 1.5 and np.array_equal(loaded.x, heavy.x)
    _run(plain, 200)
    assert np.max(np.abs(plain.x - loaded.x)) > 1e-3


def test_friction_takes_energy_out_of_a_swinging_arm():
    x0 = np.array([0.3, -0.7, 1.0, -0.5])
    free = PlantSimulator(x0=x0, command_timeout=1e9, timeout_policy='zero_torque')
    rough = PlantSimulator(arm=TwoLinkArm(viscous=(0.5, 0.5), coulomb=(1.0, 1.0)), x0=x0,
                           command_timeout=1e9, timeout_policy='zero_torque')
    e_free, e_rough = _run(free, 2000), _run(rough, 2000)
    e0 = free.arm.energy(x0[:2], x0[2:])
    assert abs(e_free[-1] - e0) / abs(e0) < 1e-6            # conserved without friction
    assert np.all(np.diff(e_rough) <= 1e-9)                  # never gained with it
    assert e_rough[-1] < e0 - 0.5


def test_a_payload_that_would_leave_no_mass_is_refused():
    with pytest.raises(ParameterError):
        PlantSimulator(payload_mass=-1.0, payload_time=1.0)
    with pytest.raises(ParameterError):
        PlantSimulator(payload_mass=0.5, payload_time=-1.0)


def test_the_sensors_quantize_positions_and_add_seeded_velocity_noise():
    res = 2 * math.pi / 2 ** 16
    sensors = JointSensors(res, 0.01, seed=3)
    rng = np.random.default_rng(0)
    xs = rng.uniform(-3.0, 3.0, (4000, 4))
    read = np.array([sensors.read(x) for x in xs])
    q_err, dq_err = read[:, :2] - xs[:, :2], read[:, 2:] - xs[:, 2:]
    assert np.all(np.abs(q_err) <= res / 2 + 1e-15)                  # nearest count
    assert np.allclose(read[:, :2] / res, np.round(read[:, :2] / res), atol=1e-6)
    assert abs(np.mean(q_err)) < res / 20 and np.std(q_err) == pytest.approx(
        res / math.sqrt(12), rel=0.05)                               # uniform rounding error
    assert np.std(dq_err) == pytest.approx(0.01, rel=0.05) and abs(np.mean(dq_err)) < 1e-3
    # seeded: the same seed reads the same; the compiled loop's draws are the same stream
    again = JointSensors(res, 0.01, seed=3)
    assert np.array_equal(np.array([again.read(x) for x in xs]), read)
    z = JointSensors(res, 0.01, seed=3).draws(len(xs))
    assert np.array_equal(xs[:, 2:] + 0.01 * z, read[:, 2:])
    exact = JointSensors()
    assert exact.exact and np.array_equal(exact.read(xs[0]), xs[0])


@pytest.mark.parametrize('kwargs', [{'position_resolution': -1e-4}, {'velocity_noise': -1.0},
                                    {'velocity_noise': math.inf}])
def test_bad_sensor_levels_are_refused(kwargs):
    with pytest.raises(ParameterError):
        JointSensors(**kwargs)
