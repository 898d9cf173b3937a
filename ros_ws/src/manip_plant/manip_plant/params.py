"""The plant's parameters, once (ftc_common.paramspec): declarations, config, docs/parameters.md."""
from __future__ import annotations

from ftc_common.command_grid import COMMAND_TRANSIT
from ftc_common.paramspec import Param, Spec, of_length
from manip_model import TwoLinkArm

from .faults import CASE3_FORMS
from .plant import TIMEOUT_POLICIES

BIG = 1e9
_PAPER = TwoLinkArm()  # the defaults: the paper's arm

SPEC = Spec('plant', (
    Param('physics_rate', 1000.0, 'RK4 step rate', 'Hz', 1.0, 1e6),
    Param('publish_rate', 1000.0, 'joint_states rate; must divide physics_rate', 'Hz',
          1.0, 1e6),
    Param('truth_rate', 100.0, 'rate of ~/true_fault and ~/true_disturbance; must divide '
          'physics_rate', 'Hz', 1.0, 1e6),
    Param('initial_position', [0.0, 0.0], 'q(0), from the horizontal', 'rad',
          check=of_length(2)),
    Param('initial_velocity', [0.0, 0.0], 'dq(0)', 'rad/s', check=of_length(2)),
    Param('l1', _PAPER.l1, 'link 1 length of the true arm', 'm', 1e-6, BIG),
    Param('l2', _PAPER.l2, 'link 2 length of the true arm', 'm', 1e-6, BIG),
    Param('m1', _PAPER.m1, 'mass at the end of link 1 of the true arm', 'kg', 1e-6, BIG),
    Param('m2', _PAPER.m2, 'mass at the end of link 2 of the true arm (before a payload)',
          'kg', 1e-6, BIG),
    Param('gravity', _PAPER.g, 'gravitational acceleration', 'm/s^2', 0.0, BIG),
    Param('viscous_friction', [0.0, 0.0], 'viscous joint friction b per joint (the models '
          'the controller and the observer hold have none)', 'N m s/rad',
          check=of_length(2, minimum=0.0)),
    Param('coulomb_friction', [0.0, 0.0], 'Coulomb joint friction level c per joint, '
          'smoothed as c tanh(dq / coulomb_velocity)', 'N m', check=of_length(2, minimum=0.0)),
    Param('coulomb_velocity', _PAPER.coulomb_velocity, 'the Coulomb term\'s smoothing velocity', 'rad/s', 1e-9,
          BIG),
    Param('payload_mass', 0.0, 'mass added to m2 from payload_time on (a gripper closing on '
          'a load; negative: one let go); m2 + payload_mass must stay > 0', 'kg', -BIG, BIG),
    Param('payload_time', 0.0, 'plant time at which the payload is taken', 's', 0.0, BIG),
    Param('position_resolution', 0.0, 'encoder resolution of the positions on joint_states '
          '(e.g. 2 pi / 2^16); 0 = exact. The truth then goes on ~/true_joint_states', 'rad',
          0.0, 1.0),
    Param('velocity_noise', 0.0, 'standard deviation of white noise on the velocities on '
          'joint_states; 0 = none. The truth then goes on ~/true_joint_states', 'rad/s', 0.0,
          BIG),
    Param('sensor_seed', 0, 'seed of the velocity noise', '', 0, 2**31 - 1),
    Param('fault_case', 0, '0 none, 1 constant, 2 slow sine, 3 fast ramp (section 5.1)', '',
          0, 3),
    Param('fault_case3_form', 'printed',
          "case 3 on [50, 80]: 'printed' 24 - 0.7(t-20) or 'triangle' 42 - 0.7(t-20)",
          choices=CASE3_FORMS),
    Param('fault_scale', 1.0, 'multiplies the fault magnitude', '', -BIG, BIG),
    Param('fault_time_shift', 0.0, 'moves fault onset and end', 's', -BIG, BIG),
    Param('fault_distribution', [1.0, 1.0], 'N, 2 x p row-major (p = 1: [N1, N2])'),
    Param('disturbance_bound', 0.0, 'bound of ||d(t)||; 0 = no disturbance', 'N m', 0.0, BIG),
    Param('disturbance_seed', 0, 'seed of the disturbance phases', '', 0, 2**31 - 1),
    Param('effort_limit', 300.0, 'torque saturation', 'N m', 1e-6, BIG, read_only=False,
          live='effort_limit'),
    Param('command_limit', 1e4, 'a command with a torque beyond this is rejected and counted '
          '(implausible: a broken or hostile publisher), never applied', 'N m', 1e-6, BIG,
          read_only=False, live='command_limit'),
    Param('command_timeout', 0.1, 'no command for this long -> timeout policy', 's', 1e-6,
          BIG, read_only=False, live='command_timeout'),
    Param('command_rate', 0.0, 'commands take effect only at the physics step right after '
          'each instant k / command_rate of plant time (a hardware loop reading its command '
          'once per cycle: what the observer\'s input model assumes; set it to the '
          "controller's control_rate with its command_grid true); one arriving in between "
          'waits for it and a newer one replaces it. 0 = at the step after arrival. Must '
          'divide physics_rate (and publish_rate in lockstep)', 'Hz', 0.0, 1e6),
    Param('timed_commands', False, "wall clock: take the controller's stamped commands "
          '(/ftc_controller/command_stamped) instead of /ftc_controller/commands and apply '
          'each at the command instant its controller predicted for it (the first instant '
          'command_transit after its stamp, ftc_common.command_grid), however early it arrives; '
          'one that arrives after it is counted late and acts at the next (unless a newer one '
          'replaces it there). Needs command_rate'),
    Param('command_transit', COMMAND_TRANSIT, "timed_commands: the controller's "
          'command_transit (the two must be equal)', 's', 0.0, 1.0),
    Param('timeout_policy', 'gravity_damping', 'what to apply without commands: '
          'gravity_damping tau = g(q) - timeout_damping dq, zero_torque, or hold_position '
          'tau = g(q) + timeout_stiffness (q_hold - q) - timeout_damping dq (q_hold: where the '
          'timeout found the arm; holds it against a fault too, as brakes would)',
          choices=TIMEOUT_POLICIES, read_only=False, live='timeout_policy'),
    Param('timeout_damping', 5.0, 'joint damping of the timeout policy', 'N m s/rad', 0.0,
          BIG, read_only=False, live='timeout_damping'),
    Param('timeout_stiffness', 100.0, 'joint stiffness of the hold_position policy',
          'N m/rad', 0.0, BIG, read_only=False, live='timeout_stiffness'),
    Param('wait_for_controller', False, 'wall clock: plant time 0 is when a command publisher '
          'is first connected (until then nothing moves and nothing is published), so that a '
          'controller that takes seconds to start does not begin the trajectory late'),
    Param('sim_time', False, 'be the clock source: publish /clock, pace by real_time_factor'),
    Param('real_time_factor', 1.0, 'sim-time speed; 0 = as fast as possible (no switching '
          'between 0 and > 0 at run time)', '', 0.0, 1e4, read_only=False,
          live='real_time_factor'),
    Param('duration', 0.0, 'stop after this much plant time; 0 = run until shut down', 's',
          0.0, BIG),
    Param('lockstep', False, "sim time: wait at each sample for the controller's stamped "
          'command (deterministic runs; ftc_common.lockstep)'),
    Param('lockstep_participants', ['ftc_controller'],
          'lockstep: the nodes that must have joined before t = 0'),
    Param('lockstep_settle', 1.0, 'lockstep: wall time between the last join and the first '
          'sample', 's', 0.0, 600.0),
    Param('safety_velocity_limit', 0.0, 'stop the run when a joint speed exceeds this (a '
          'diverging loop); 0 = never', 'rad/s', 0.0, BIG),
    Param('progress_period', 0.0, 'log the plant time every this much of it; 0 = never', 's',
          0.0, BIG),
    Param('run_status_file', '', 'write the run status (JSON: state, plant time, reason, '
          "counters) here when the run ends; '' = nowhere"),
    Param('joint_names', ['joint1', 'joint2'], 'names in joint_states', check=of_length(2)),
    Param('diagnostics_period', 1.0, '/diagnostics period', 's', 0.01, 3600.0),
))
