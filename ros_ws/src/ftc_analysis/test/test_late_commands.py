"""Late commands, as a loaded machine delivers them on the wall clock: the loop closed on its
own observer survives them only if the plant switches the torque on the control grid.

A command that acts whenever it arrives puts the torque switch anywhere in the sample
interval, while the observer integrates the sample's effort from one physics step after the
sample (its input model). The difference reads as a fault; the controller compensates it,
which moves the next torque step, which the observer reads as a larger fault: the estimate
saturates without any fault and the arm is lost (the wall-clock soak's safety stop under a
CPU hog). On the grid the switch is where the observer assumes it, whenever the command
arrived, and lateness only costs the predictor a period now and then."""
from __future__ import annotations

import numpy as np
import pytest

from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate


def _run(command_grid: bool, late_steps: int | None, seconds: float = 12.0):
    scn = from_dict({
        'name': 'late', 'duration': seconds,
        'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
        'plant': {'fault_case': 0, 'command_grid': command_grid}, 'network': {'delay': 0.5},
        'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
        'fault_estimate': 'observer', 'observer': {'design': 'certified',
                                                   'jump_detection': True}})
    rng = np.random.default_rng(1)
    r = simulate(scn, command_lateness=None if late_steps is None else
                 (lambda i: rng.integers(0, late_steps + 1)))
    settled = r.t > 5.0  # after the start transient
    f_err = np.abs(r.f_hat[settled]).max()  # no fault: every N m of f_hat is an error
    rms = np.sqrt(np.mean((r.q - r.q_des)[settled] ** 2, axis=0))
    return f_err, rms, r


@pytest.fixture(scope='module')
def on_time():
    return _run(True, None)


def test_on_the_grid_late_commands_leave_the_estimate_alone(on_time):
    f_err, rms, r = _run(True, 4)  # up to 4 ms late: most miss their command step
    assert r.diverged_at is None
    assert f_err < 0.05, f_err
    # what is left is the predictor's: a command that missed its step acts a period later
    assert np.all(rms < 0.15), (rms, on_time[1])


@pytest.mark.slow  # (conftest.py) more than ~5 s of CPU
def test_on_arrival_the_same_lateness_is_read_as_a_fault(on_time):
    # (40 s: the jump detector's noise floor takes the off-grid switches for noise, so the
    # estimate drifts off slowly instead of jumping: 0.16 N m at 12 s, saturated by 40 s)
    f_err, rms, r = _run(False, 4, seconds=40.0)
    assert f_err > 5.0, f_err
    assert np.all(rms > 5 * on_time[1]), (rms, on_time[1])


def test_commands_on_time_give_the_same_loop_either_way(on_time):
    # the reference loop, through the lateness queue at 0, and on arrival: one loop
    for grid in (True, False):
        f_err, rms, r = _run(grid, 0)
        assert np.array_equal(r.q, on_time[2].q) and np.array_equal(r.f_hat, on_time[2].f_hat)
    assert on_time[0] < 0.05
