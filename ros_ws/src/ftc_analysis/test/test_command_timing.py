"""command_timing against the plant itself: the reference loop's commands, on time and made
late by a known number of physics steps (ftc_analysis.sim's command_lateness), read back from
what the plant's samples report."""
from __future__ import annotations

import numpy as np
import pytest

from ftc_analysis.command_timing import command_timing
from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate
from ftc_controller.runtime import ControllerRuntime
from ftc_analysis.components import component_parameters


def _scenario(control: float):
    return from_dict({
        'name': 'timing', 'duration': 3.0,
        'rates': {'physics': 1000.0, 'publish': control, 'control': control},
        'plant': {'fault_case': 3, 'fault_time_shift': -15.0}, 'network': {'delay': 0.1},
        'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
        'fault_estimate': 'oracle'})


def _timing(scn, lateness=None):
    r = simulate(scn, command_lateness=lateness)
    act_time = ControllerRuntime(component_parameters(scn)['ftc_controller']).loop.act_time
    c = r.extras['commands']
    return command_timing(c[:, 0], c[:, 1:], r.t, r.u, act_time), r


@pytest.mark.parametrize('control', [200.0, 500.0, 1000.0])
def test_the_reference_loop_acts_every_command_when_predicted(control):
    t, r = _timing(_scenario(control))
    assert t.commands == len(r.extras['commands']) > 0.95 * 3.0 * control
    # a few torques repeat (the law's saturation, the first ticks), the rest are matched
    assert t.matched > 0.9 * t.commands, t.row()
    assert t.on_time == t.matched and t.never == 0, t.row()


@pytest.mark.parametrize('steps', [1, 3])
def test_a_command_late_by_steps_acts_one_period_late(steps):
    """At 200 Hz a command instant comes every 5 physics steps, one step after the tick: a
    command that reaches the plant 1-4 steps late misses it and acts at the next one."""
    scn = _scenario(200.0)
    t, _ = _timing(scn, lambda i: steps)
    assert t.matched > 0.9 * t.commands, t.row()
    assert t.late == t.matched and t.on_time == t.early == 0, t.row()
    assert np.allclose(t.late_by_s, 0.005), np.unique(t.late_by_s)


def test_random_lateness_splits_into_on_time_and_late():
    rng = np.random.default_rng(3)
    late = rng.integers(0, 2, size=10_000)  # 0: on time, 1: one step late (misses)
    t, _ = _timing(_scenario(200.0), lambda i: late[i])
    assert t.early == 0 and t.on_time + t.late == t.matched, t.row()
    # a late command acts a period late, or never when the next one is on time (the plant
    # takes the newest at an instant): missed = late + never, in the share drawn late
    missed = (t.late + t.never) / (t.matched + t.never)
    assert t.never > 0 and abs(missed - late[:t.commands].mean()) < 0.05, t.row()
