"""The plant's command grid (command_rate): a command switches the torque only at the physics
step right after an instant k / command_rate, whenever it arrived, so the sample's effort is
what acts from one physics step after the sample until one step after the next."""
from __future__ import annotations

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


# -- timed commands (set_command not_before): each acts at the instant its tick predicted ------

@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 55), st.integers(0, 11)), min_size=1, max_size=12,
                unique_by=lambda a: a[1]))
def test_a_timed_command_acts_at_its_instant_however_early_and_late_ones_at_the_next(commands):
    """(arrival step, index j of its instant 5 j + 1 [ms] on the 200 Hz grid); torques are
    distinct so that each can be followed."""
    sim = PlantSimulator(command_rate=200.0, command_timeout=10.0,
                         timeout_policy='zero_torque')
    by_step: dict[int, list] = {}
    for n, (arrival, j) in enumerate(commands):
        by_step.setdefault(arrival, []).append((n, j))
    applied = []
    for k in range(61):
        for n, j in by_step.get(k, []):
            sim.set_command([float(n + 1), 0.0], not_before=(5 * j + 1) * 1e-3)
        applied.append(float(sim.step()[0]))
    # the torque switches at command steps only
    assert all(applied[k] == applied[k - 1] or k % 5 == 1 for k in range(1, 61))
    # each command acts from the first command step at or after both its instant and arrival
    # (the newest of those due there wins): expected from the same rule, stated directly
    expected, held = [], 0.0
    for k in range(61):
        if k % 5 == 1:
            due = [n for n, (a, j) in enumerate(commands)
                   if a <= k and 5 * j + 1 <= k and not any(
                       k2 % 5 == 1 and max(a, 5 * j + 1) <= k2 < k for k2 in range(k))]
            if due:
                held = float(max(due, key=lambda n: (commands[n][0], n)) + 1)
        expected.append(held)
    assert applied == expected
    late = sum(1 for a, j in commands if a > 5 * j + 1)
    assert sim.counters.commands_late == late
    assert sim.counters.commands_accepted == len(commands)


def test_an_early_timed_command_waits_for_its_instant_past_earlier_command_steps():
    sim = PlantSimulator(command_rate=200.0, command_timeout=10.0,
                         timeout_policy='zero_torque')
    sim.set_command([7.0, 0.0], not_before=0.011)  # arrives at step 0 for step 11
    sim.set_command([3.0, 0.0], not_before=0.001)  # arrives later, for step 1
    applied = [float(sim.step()[0]) for _ in range(16)]
    assert applied == [0.0] + [3.0] * 10 + [7.0] * 5
    assert sim.counters.commands_late == sim.counters.commands_superseded == 0


def test_timed_commands_need_a_grid_and_a_finite_instant():
    assert 'command_rate' in PlantSimulator().set_command([1.0, 0.0], not_before=0.001)
    sim = PlantSimulator(command_rate=200.0)
    assert 'finite' in sim.set_command([1.0, 0.0], not_before=float('nan'))
    assert sim.counters.commands_rejected == 1 and sim.counters.commands_accepted == 0


def test_the_runtime_applies_a_stamped_command_at_the_controllers_act_time():
    """The plant's instant and the controller's prediction come from one function: a wall-clock
    tick at 12.3 ms with a 3 ms transit acts at 16 ms (+1 ms offset, the 5 ms grid), as the
    controller's act_time says."""
    from ftc_common.command_grid import act_instant
    from manip_plant.params import SPEC
    from manip_plant.runtime import PlantRuntime
    rt = PlantRuntime(SPEC.resolve({'physics_rate': 1000.0, 'publish_rate': 200.0,
                                    'command_rate': 200.0, 'timed_commands': True,
                                    'command_transit': 0.003, 'command_timeout': 10.0}))
    assert act_instant(0.0123, 0.005, 0.001, 0.003) == pytest.approx(0.016)
    for _ in range(5):
        rt.step()
    assert rt.set_timed_command([2.0, 0.0], 0.0123) is None  # at 5 ms: waits for 16 ms
    applied = []
    for _ in range(15):
        applied.append(float(rt.sim.held_torque()[0]))
        rt.step()
    assert applied.index(2.0) == 16 - 5
    assert 'from plant time' in rt.set_timed_command([2.0, 0.0], 5.0)
    with pytest.raises(ValueError, match='timed_commands needs command_rate'):
        PlantRuntime(SPEC.resolve({'timed_commands': True}))
