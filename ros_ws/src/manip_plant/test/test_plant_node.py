"""The plant node in an rclpy executor, talked to by a test node over DDS."""
from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftc_common.stamps import stamp_to_ns
from ftc_common.testing import params as _params
from ftc_common.testing import ros_context, spin_until
from manip_model import rk4_arm_step
from manip_plant.faults import fault_case
from ftc_common.qos import LIVE_WRITER_QOS, LOSSLESS_QOS, STATE_QOS
from manip_plant.plant_node import PlantNode



class Probe(Node):
    """Collects joint_states, true fault, /clock and /diagnostics; sends commands."""

    def __init__(self, context, qos=STATE_QOS, command_qos=LIVE_WRITER_QOS):
        super().__init__('probe', context=context)
        self.states: list[JointState] = []
        self.faults: list[JointState] = []
        self.clock: list[int] = []
        self.diag: list[DiagnosticArray] = []
        self.create_subscription(JointState, '/joint_states', self.states.append, qos)
        self.create_subscription(JointState, '/plant/true_fault', self.faults.append, qos)
        self.create_subscription(ClockMsg, '/clock', lambda m: self.clock.append(
            stamp_to_ns(m.clock)), 100)
        self.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, 10)
        self.cmd = self.create_publisher(Float64MultiArray, '/ftc_controller/commands',
                                         command_qos)

    def send(self, values):
        self.cmd.publish(Float64MultiArray(data=list(values)))


def _wait_connected(executor, probe, plant):
    assert spin_until(executor, lambda: probe.cmd.get_subscription_count() > 0
                      and plant._pub_state.get_subscription_count() > 0, 10.0)


def _offline_replay(plant: PlantNode, states: list[JointState], fault) -> float:
    """Largest |q_published - q_offline| [rad] integrating the published efforts offline."""
    sim = plant.sim
    N = sim.N
    t0 = (stamp_to_ns(states[0].header.stamp) - plant.start_stamp_ns) * 1e-9
    x = np.array(list(states[0].position) + list(states[0].velocity))
    worst = 0.0
    for k, msg in enumerate(states[:-1]):
        t = t0 + k * sim.h
        u = np.array(msg.effort)
        taus = [u + N @ fault(s) for s in (t, t + 0.5 * sim.h, t + sim.h)]
        x = rk4_arm_step(sim.arm, x, *taus, sim.h)
        nxt = states[k + 1]
        worst = max(worst, float(np.max(np.abs(x[:2] - np.array(nxt.position)))))
    return worst


def test_state_matches_offline_integration_and_stamps_are_exact():
    with ros_context() as (ctx, ex):
        plant = PlantNode(context=ctx, parameter_overrides=_params(
            fault_case=3, fault_time_shift=-20.0, initial_position=[0.2, -0.3]))
        probe = Probe(ctx, LOSSLESS_QOS)  # every sample: a stall here must not lose one
        ex.add_node(plant)
        ex.add_node(probe)
        _wait_connected(ex, probe, plant)
        probe.states.clear()
        sent = set()
        timer = probe.create_timer(0.005, lambda: (
            sent.add((v := (10.0 * math.sin(len(sent) * 0.05), 3.0)))
            or probe.send(v)))
        assert spin_until(ex, lambda: len(probe.states) >= 1500, 30.0)
        timer.cancel()
        states = list(probe.states)
        stamps = np.array([stamp_to_ns(m.header.stamp) for m in states])
        assert np.all(np.diff(stamps) == 1_000_000), 'a sample is missing or its stamp is off'
        assert all(m.name == ['joint1', 'joint2'] for m in states)
        commanded = [m for m in states if tuple(m.effort) in sent]
        assert len(commanded) > 0.8 * len(states)
        assert _offline_replay(plant, states, fault_case(3, time_shift=-20.0)) < 1e-9
        # true fault topic carries N f(t) at the same stamps
        fmap = {stamp_to_ns(m.header.stamp): m.effort for m in probe.faults}
        for m in states[::97]:
            ns = stamp_to_ns(m.header.stamp)
            if ns in fmap:
                t = (ns - plant.start_stamp_ns) * 1e-9
                assert np.allclose(fmap[ns], [0.7 * t, 0.7 * t], atol=1e-9)


def test_bad_commands_dropped_counted_and_reported():
    with ros_context() as (ctx, ex):
        plant = PlantNode(context=ctx, parameter_overrides=_params(diagnostics_period=0.2))
        probe = Probe(ctx)
        ex.add_node(plant)
        ex.add_node(probe)
        _wait_connected(ex, probe, plant)
        good = (4.0, 1.0)
        for bad in ([math.nan, 0.0], [1.0, 2.0, 3.0], [math.inf, 1.0]):
            probe.send(good)
            probe.send(bad)
            spin_until(ex, lambda: False, 0.05)
        assert spin_until(ex, lambda: plant.sim.counters.commands_rejected == 3, 5.0)
        assert all(math.isfinite(v) for m in probe.states for v in m.effort)
        assert all(len(m.effort) == 2 for m in probe.states)
        probe.diag.clear()
        assert spin_until(ex, lambda: any(
            kv.key == 'commands_rejected' and kv.value == '3'
            for d in probe.diag for s in d.status for kv in s.values), 5.0)


@pytest.mark.wallclock  # command_timeout is wall time (conftest.py)
# a writer offering the lease (the graph's), and one with ROS's default QoS (no lease), heard
# alike; the silence of either is the timeout policy's
@pytest.mark.parametrize('command_qos', [LIVE_WRITER_QOS, QoSProfile(depth=10)],
                         ids=['leased', 'default_qos'])
def test_timeout_policy_holds_the_arm_before_and_after_commands(command_qos):
    with ros_context() as (ctx, ex):
        plant = PlantNode(context=ctx, parameter_overrides=_params(
            initial_position=[0.4, 0.3], initial_velocity=[1.0, -0.5], command_timeout=0.05,
            diagnostics_period=0.2))
        probe = Probe(ctx, command_qos=command_qos)
        ex.add_node(plant)
        ex.add_node(probe)
        assert spin_until(ex, lambda: len(probe.states) > 200, 10.0)
        arm = plant.sim.arm
        for m in probe.states[:200]:
            q, dq = np.array(m.position), np.array(m.velocity)
            assert np.allclose(m.effort, arm.gravity(q) - 5.0 * dq, atol=1e-9)
        # commands for a while, then silence: the policy comes back after command_timeout
        timer = probe.create_timer(0.01, lambda: probe.send((1.5, -0.5)))
        assert spin_until(ex, lambda: sum(1 for m in probe.states if
                                          list(m.effort) == [1.5, -0.5]) > 100, 10.0)
        timer.cancel()
        n = len(probe.states)
        assert spin_until(ex, lambda: len(probe.states) > n + 400, 10.0)
        # by the plant's own stamps: every sample from command_timeout (+ one command
        # period, the commands' own spacing) after the last commanded one is the policy's
        stamps = np.array([stamp_to_ns(m.header.stamp) for m in probe.states])
        last = max(i for i, m in enumerate(probe.states) if list(m.effort) == [1.5, -0.5])
        after = [m for m, s in zip(probe.states, stamps) if s >= stamps[last] + 60_000_000]
        assert len(after) >= 50, len(after)
        assert all(np.allclose(m.effort, arm.gravity(np.array(m.position))
                               - 5.0 * np.array(m.velocity), atol=1e-9) for m in after)
        # the plant says which of its command writers offer no lease
        unleased = '0' if command_qos is LIVE_WRITER_QOS else '1'
        probe.diag.clear()
        assert spin_until(ex, lambda: any(
            kv.key == 'command_writers_unleased' and kv.value == unleased
            for d in probe.diag for s in d.status for kv in s.values), 5.0)


def test_sim_time_clock_source_runs_to_duration():
    with ros_context() as (ctx, ex):
        plant = PlantNode(context=ctx, parameter_overrides=_params(
            sim_time=True, real_time_factor=0.0, duration=1.0, publish_rate=500.0))
        follower = Node('follower', context=ctx,
                        parameter_overrides=_params(use_sim_time=True))
        probe = Probe(ctx)
        for n in (plant, follower, probe):
            ex.add_node(n)
        assert spin_until(ex, lambda: plant.finished.done(), 30.0)
        spin_until(ex, lambda: len(probe.states) >= 500, 5.0)
        stamps = [stamp_to_ns(m.header.stamp) for m in probe.states]
        assert stamps[-1] == 998_000_000 and np.all(np.diff(stamps) == 2_000_000)
        assert spin_until(ex, lambda: probe.clock and probe.clock[-1] == stamps[-1], 5.0)
        assert set(probe.clock) <= set(stamps)
        # a use_sim_time node follows the plant's /clock
        assert spin_until(ex, lambda: follower.get_clock().now().nanoseconds == stamps[-1], 5.0)
        assert abs(plant.sim.t - 1.0) < 1e-12


@pytest.mark.parametrize('overrides,reason', [
    ({'physics_rate': -1.0}, 'out of range'),
    ({'publish_rate': 300.0}, 'must divide'),
    ({'m1': 0.0}, 'out of range'),
    ({'fault_case3_form': 'zigzag'}, 'fault_case3_form'),
    ({'fault_distribution': [1.0, 1.0, 1.0]}, 'fault_distribution'),
    ({'sim_time': True, 'use_sim_time': True}, 'clock source'),
])
def test_invalid_parameters_rejected_with_reason(overrides, reason):
    with ros_context() as (ctx, _):
        with pytest.raises(Exception, match=reason):
            PlantNode(context=ctx, parameter_overrides=_params(**overrides))


def test_runtime_parameter_change_validated():
    with ros_context() as (ctx, _):
        plant = PlantNode(context=ctx)
        bad = plant.set_parameters([Parameter('timeout_policy', value='explode')])[0]
        assert not bad.successful and 'timeout_policy' in bad.reason
        assert plant.sim.timeout_policy == 'gravity_damping'
        ok = plant.set_parameters([Parameter('effort_limit', value=50.0)])[0]
        assert ok.successful and plant.sim.effort_limit == 50.0
        ro = plant.set_parameters([Parameter('physics_rate', value=10.0)])[0]
        assert not ro.successful


@pytest.mark.wallclock  # command_timeout is wall time (conftest.py)
def test_every_live_parameter_takes_effect_at_each_end_of_its_range_or_is_refused():
    """Each live parameter set at run time to each end of its documented range changes the
    torque the plant applies from the next sample on (as its /joint_states report it); beyond
    its range, or real_time_factor on a wall-clock plant, the change is refused with the
    reason."""
    from manip_plant.params import SPEC
    live = {p.name for p in SPEC if not p.read_only}
    assert live == {'effort_limit', 'command_limit', 'command_timeout', 'timeout_policy',
                    'timeout_damping', 'timeout_stiffness', 'real_time_factor'}, live
    with ros_context() as (ctx, ex):
        plant = PlantNode(context=ctx, parameter_overrides=_params(
            initial_position=[0.4, 0.3], initial_velocity=[1.0, -0.5]))
        probe = Probe(ctx)
        ex.add_node(plant)
        ex.add_node(probe)
        _wait_connected(ex, probe, plant)
        assert spin_until(ex, lambda: len(probe.states) > 100, 10.0)  # running
        arm, c = plant.sim.arm, plant.sim.counters

        def set_(name, value, ok=True):
            r = plant.set_parameters([Parameter(name, value=value)])[0]
            assert r.successful == ok, (name, value, r.reason)
            return plant.get_clock().now().nanoseconds  # what follows is stamped after it

        def after(t_ns, n=60):
            """The first n samples stamped from 2 ms after t_ns (samples reach the probe
            some way behind the plant on this one-thread executor: waited for, not timed)."""
            got, seen = [], [0]

            def enough() -> bool:
                for m in probe.states[seen[0]:]:
                    if stamp_to_ns(m.header.stamp) > t_ns + 2_000_000:
                        got.append(m)
                seen[0] = len(probe.states)
                return len(got) >= n
            assert spin_until(ex, enough, 20.0), len(got)
            return got[:n]

        def policy_torque(m, K=0.0, D=5.0, q_hold=None):
            q, dq = np.array(m.position), np.array(m.velocity)
            hold = 0.0 if q_hold is None else K * (q_hold - q)
            return np.clip(arm.gravity(q) + hold - D * dq, -300.0, 300.0)

        # command_timeout at its largest: a command is held however long no other comes
        set_('command_timeout', SPEC['command_timeout'].max)
        probe.send((4.0, 1.0))
        assert spin_until(ex, lambda: c.commands_accepted == 1, 5.0)
        t = set_('effort_limit', SPEC['effort_limit'].max)
        assert all(list(m.effort) == [4.0, 1.0] for m in after(t, 300))
        # effort_limit at its smallest: the same command saturated
        t = set_('effort_limit', SPEC['effort_limit'].min)
        assert all(list(m.effort) == [1e-6, 1e-6] for m in after(t))
        set_('effort_limit', 300.0)
        # command_limit at its smallest: a 4 N m command refused; at its largest, taken
        set_('command_limit', SPEC['command_limit'].min)
        probe.send((4.0, 1.0))
        assert spin_until(ex, lambda: c.commands_rejected == 1, 5.0)
        set_('command_limit', SPEC['command_limit'].max)
        probe.send((4.0, 1.0))
        assert spin_until(ex, lambda: c.commands_accepted == 2, 5.0)
        # command_timeout at its smallest: the policy from the next sample on
        t = set_('command_timeout', SPEC['command_timeout'].min)
        assert all(np.allclose(m.effort, policy_torque(m), atol=1e-9) for m in after(t))
        # the policy's gains at each end, and each policy
        t = set_('timeout_damping', SPEC['timeout_damping'].min)
        assert all(np.allclose(m.effort, policy_torque(m, D=0.0), atol=1e-9) for m in after(t))
        t = set_('timeout_damping', SPEC['timeout_damping'].max)
        got = after(t)
        assert all(np.allclose(m.effort, policy_torque(m, D=1e9), atol=1e-9) for m in got)
        assert any(np.max(np.abs(m.effort)) == 300.0 for m in got)  # saturated
        set_('timeout_damping', 5.0)
        t = set_('timeout_policy', 'zero_torque')
        assert all(list(m.effort) == [0.0, 0.0] for m in after(t))
        for K in (SPEC['timeout_stiffness'].min, SPEC['timeout_stiffness'].max):
            set_('timeout_stiffness', K)
            t = set_('timeout_policy', 'hold_position')  # re-armed: q_hold where it begins
            got = after(t)
            q_hold = plant.sim.q_hold.copy()
            assert all(np.allclose(m.effort, policy_torque(m, K=K, q_hold=q_hold), atol=1e-6)
                       for m in got[5:]), K
            set_('timeout_policy', 'gravity_damping')
        # refused, with the reason, and nothing changed
        r = plant.set_parameters([Parameter('real_time_factor', value=2.0)])[0]
        assert not r.successful and 'sim_time' in r.reason, r.reason
        for name in sorted(live - {'timeout_policy', 'real_time_factor'}):
            r = plant.set_parameters([Parameter(name, value=SPEC[name].max * 10)])[0]
            assert not r.successful and r.reason, name
        r = plant.set_parameters([Parameter('timeout_policy', value='let_go')])[0]
        assert not r.successful and 'hold_position' in r.reason, r.reason
        assert plant.sim.effort_limit == 300.0 and plant.sim.timeout_policy == 'gravity_damping'
