"""The plant's command grid (command_rate): a command switches the torque only at the physics
step right after an instant k / command_rate, whenever it arrived, so the sample's effort is
what acts from one physics step after the sample until one step after the next."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from manip_model import ParameterError
from manip_plant.plant import PlantSimulator


def _run(arrivals: dict[int, float], steps: int,
         command_rate: float) -> tuple[list[float], PlantSimulator]:
    """Torque applied at each step, joint 1, and the plant; arrivals: step index -> command
    (set before that step)."""
    sim = PlantSimulator(command_rate=command_rate, command_timeout=10.0)
    applied = []
    for k in range(steps):
        if k in arrivals:
            sim.set_command([arrivals[k], 0.0])
        applied.append(float(sim.step()[0]))
    return applied, sim


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(st.integers(0, 59), st.floats(-50, 50, allow_nan=False), min_size=1,
                       max_size=12))
def test_the_torque_switches_only_one_step_after_a_grid_instant(arrivals):
    applied, sim = _run(arrivals, 60, 200.0)  # 1 kHz physics: instants every 5 steps
    for k in range(1, 60):
        if applied[k] != applied[k - 1]:
            assert k % 5 == 1, (k, applied[k - 1], applied[k])
    # at each command step the newest command that arrived by then acts
    for k in range(1, 60, 5):
        before = [a for a in sorted(arrivals) if a <= k]
        if before:
            assert applied[k] == pytest.approx(arrivals[before[-1]])
    # accepted on arrival; the ones replaced before their step are counted
    assert sim.counters.commands_accepted == len(arrivals)
    acted = {max(a for a in arrivals if a <= k) for k in range(1, 60, 5)
             if any(a <= k for a in arrivals)}
    waiting = [a for a in arrivals if a > 56]  # after the last command step: still pending
    assert sim.counters.commands_superseded == len(arrivals) - len(acted) - (
        1 if waiting else 0)


def test_on_arrival_and_one_step_grids_are_the_old_behaviour():
    arrivals = {0: 1.0, 3: 2.0, 4: 3.0, 7: -1.0}
    expected = [1.0, 1.0, 1.0, 2.0, 3.0, 3.0, 3.0, -1.0, -1.0, -1.0]
    for rate in (0.0, 1000.0):
        applied, sim = _run(arrivals, 10, rate)
        assert applied == expected and sim.counters.commands_superseded == 0
        # two before one step: the first never acts
        sim.set_command([5.0, 0.0])
        sim.set_command([6.0, 0.0])
        assert sim.counters.commands_superseded == 1 and sim.step()[0] == 6.0


def test_lockstep_refuses_a_command_grid_off_its_rounds():
    from manip_plant.params import SPEC
    from manip_plant.runtime import PlantRuntime
    base = {'physics_rate': 1000.0, 'publish_rate': 200.0, 'truth_rate': 200.0,
            'lockstep': True, 'sim_time': True}
    PlantRuntime(SPEC.resolve({**base, 'command_rate': 200.0}))
    PlantRuntime(SPEC.resolve({**base, 'command_rate': 1000.0}))
    with pytest.raises(ValueError, match='lockstep needs command_rate'):
        PlantRuntime(SPEC.resolve({**base, 'command_rate': 100.0}))


def test_a_waiting_command_is_reported_as_held_only_once_it_acts():
    sim = PlantSimulator(command_rate=200.0, command_timeout=10.0)
    sim.set_command([4.0, 0.0])       # step 0: waits for step 1
    sim.step()
    assert sim.held_torque()[0] == 4.0
    for _ in range(2):
        sim.step()                    # steps 1, 2
    sim.set_command([9.0, 0.0])       # before step 3: waits for step 6
    for _ in range(3):
        # the sample at step 5 (taken before it) reports the torque step 5 applies
        assert sim.held_torque()[0] == 4.0
        sim.step()                    # steps 3, 4, 5
    assert sim.held_torque()[0] == 9.0  # what step 6 applies
    sim.step()
    assert sim.applied[0] == 9.0


def test_a_timeout_counts_from_when_a_command_acts():
    sim = PlantSimulator(command_rate=200.0, command_timeout=0.004,
                         timeout_policy='zero_torque')
    for _ in range(2):
        sim.step()
    sim.set_command([5.0, 0.0])      # acts from step 6
    assert [float(sim.step()[0]) for _ in range(9)] == [0.0] * 4 + [5.0] * 5
    assert float(sim.step()[0]) == 0.0  # step 11: 5 ms after it acted


@pytest.mark.parametrize('rate', [300.0, 2000.0, -5.0])
def test_a_command_rate_that_does_not_divide_the_physics_rate_is_refused(rate):
    with pytest.raises(ParameterError, match='command_rate'):
        PlantSimulator(command_rate=rate)
