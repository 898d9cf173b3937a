"""controller_node in an rclpy executor: silence without samples, bad samples, parameters."""
from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftc_common.stamps import ns_to_stamp
from ftc_common.testing import params as _params
from ftc_common.testing import ros_context, spin_until
from ftc_common.qos import LIVE_WRITER_QOS
from ftc_controller.controller_node import ControllerNode



class Rig(Node):
    def __init__(self, context, sample_qos=LIVE_WRITER_QOS):
        super().__init__('rig', context=context)
        self.cmds: list[list[float]] = []
        self.diag: list[DiagnosticArray] = []
        self.create_subscription(Float64MultiArray, '/ftc_controller/commands',
                                 lambda m: self.cmds.append(list(m.data)), 100)
        self.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, 10)
        self.pub = self.create_publisher(JointState, '/joint_states_delayed', sample_qos)

    def sample(self, t_ns, q, dq, effort=(0.0, 0.0), names=('joint1', 'joint2')):
        msg = JointState(name=list(names), position=list(q), velocity=list(dq),
                         effort=list(effort))
        msg.header.stamp = ns_to_stamp(t_ns)
        self.pub.publish(msg)


def test_no_sample_no_command_and_says_so():
    with ros_context() as (ctx, ex):
        ctl = ControllerNode(context=ctx, parameter_overrides=_params(diagnostics_period=0.1))
        rig = Rig(ctx)
        ex.add_node(ctl)
        ex.add_node(rig)
        # both: under load the first /diagnostics can go out after a single tick
        assert spin_until(ex, lambda: any('no delayed sample' in s.message
                                          for d in rig.diag for s in d.status)
                          and ctl.counters['stale_ticks'] > 10, 5.0)
        assert rig.cmds == [] and ctl.counters['stale_ticks'] > 10


@pytest.mark.wallclock  # stale_timeout is wall time (conftest.py)
@pytest.mark.parametrize('sample_qos', [LIVE_WRITER_QOS, QoSProfile(depth=10)],
                         ids=['leased', 'default_qos'])
def test_commands_follow_samples_and_stop_when_they_go_stale(sample_qos):
    # a writer with ROS's default QoS (no lease) is heard as the graph's own; its silence is
    # stale_timeout's
    with ros_context() as (ctx, ex):
        ctl = ControllerNode(context=ctx, parameter_overrides=_params(
            delay_compensation='none', time_origin=-1.0, stale_timeout=0.05))
        rig = Rig(ctx, sample_qos)
        ex.add_node(ctl)
        ex.add_node(rig)
        assert spin_until(ex, lambda: rig.pub.get_subscription_count() > 0
                          and ctl._pub.get_subscription_count() > 0, 10.0)
        clock = rig.get_clock()
        timer = rig.create_timer(0.002, lambda: rig.sample(clock.now().nanoseconds,
                                                           (0.1, 0.2), (0.0, 0.0)))
        assert spin_until(ex, lambda: len(rig.cmds) > 50, 10.0)
        timer.cancel()
        # with q = (0.1, 0.2), dq(0+) ~ 0 the torque is about gravity plus PD on -q
        assert all(len(c) == 2 and all(math.isfinite(v) for v in c) for c in rig.cmds)
        spin_until(ex, lambda: False, 0.2)
        n = len(rig.cmds)
        spin_until(ex, lambda: False, 0.3)
        assert len(rig.cmds) == n, 'still commanding on a stale sample'
        assert ctl._sample_watch.unleased == (0 if sample_qos is LIVE_WRITER_QOS else 1)


def test_an_estimate_from_a_default_qos_writer_is_taken():
    """The estimate input matches ROS's default QoS too; a best-effort writer (the sensor-data
    profile) is not matched: the control path's readers are reliable (lockstep needs every
    message), and rclpy reports the mismatch in the writer's process."""
    with ros_context() as (ctx, ex):
        ctl = ControllerNode(context=ctx, parameter_overrides=_params(
            fault_estimate_source='observer', max_stamp_offset=1e10, max_future_stamp=1e10))
        rig = Rig(ctx)
        plain = rig.create_publisher(JointState, '/fault_observer/fault_estimate',
                                     QoSProfile(depth=10))
        sensor = rig.create_publisher(JointState, '/fault_observer/fault_estimate',
                                      qos_profile_sensor_data)
        ex.add_node(ctl)
        ex.add_node(rig)
        assert spin_until(ex, lambda: plain.get_subscription_count() > 0, 10.0)
        msg = JointState(name=['joint1', 'joint2'], effort=[2.5, -1.0])
        msg.header.stamp = ns_to_stamp(1_000_000_000)
        plain.publish(msg)
        assert spin_until(ex, lambda: ctl.runtime.f_stamp_ns == 1_000_000_000, 5.0)
        taken = ctl.runtime.f_hat.copy()
        msg.effort = [7.0, 7.0]
        msg.header.stamp = ns_to_stamp(2_000_000_000)
        sensor.publish(msg)
        spin_until(ex, lambda: False, 0.3)
        assert ctl.runtime.f_stamp_ns == 1_000_000_000
        assert np.array_equal(ctl.runtime.f_hat, taken) and np.any(taken != 0.0)
        assert sensor.get_subscription_count() == 0


def test_bad_samples_dropped_and_counted():
    with ros_context() as (ctx, ex):
        # synthetic stamps of a few seconds against the wall clock: no stamp bound here
        ctl = ControllerNode(context=ctx, parameter_overrides=_params(max_stamp_offset=1e10, max_future_stamp=1e10))
        rig = Rig(ctx)
        ex.add_node(ctl)
        ex.add_node(rig)
        assert spin_until(ex, lambda: rig.pub.get_subscription_count() > 0, 10.0)
        rig.sample(2_000_000_000, (0.1, math.nan), (0.0, 0.0))
        rig.sample(2_000_000_000, (0.1, 0.2), (0.0,))
        rig.sample(2_000_000_000, (0.1, 0.2), (0.0, 0.0), names=('a', 'b'))
        rig.sample(2_000_000_000, (0.1, 0.2), (0.0, 0.0), effort=())  # no torque: not zero
        rig.sample(3_000_000_000, (0.1, 0.2), (0.0, 0.0))
        rig.sample(2_500_000_000, (0.1, 0.2), (0.0, 0.0))  # older than the last one
        assert spin_until(ex, lambda: ctl.counters['samples_dropped'] == 5
                          and ctl.counters['samples'] == 1, 5.0)
        assert np.allclose(ctl.runtime.latest[1], [0.1, 0.2, 0.0, 0.0])


@pytest.mark.parametrize('overrides,reason', [
    ({'controller': 'pdsmc', 'pdsmc.Ks': [3.0, -5.0]}, 'positive definite'),
    ({'controller': 'pd_comp', 'pd_comp.KP': [30.0, 0.0]}, 'positive definite'),
    ({'controller': 'mpc'}, 'controller must be one of'),
    ({'delay_compensation': 'smith'}, 'delay_compensation'),
    ({'control_rate': 0.0}, 'out of range'),
])
def test_invalid_parameters_rejected_with_reason(overrides, reason):
    with ros_context() as (ctx, _):
        with pytest.raises(Exception, match=reason):
            ControllerNode(context=ctx, parameter_overrides=_params(**overrides))


def test_a_future_stamp_is_dropped_and_never_becomes_the_reference():
    """One sample stamped an hour ahead must not make every real sample after it 'older'."""
    with ros_context() as (ctx, ex):
        ctl = ControllerNode(context=ctx, parameter_overrides=_params(
            delay_compensation='none', time_origin=-1.0))
        rig = Rig(ctx)
        ex.add_node(ctl)
        ex.add_node(rig)
        assert spin_until(ex, lambda: rig.pub.get_subscription_count() > 0
                          and ctl._pub.get_subscription_count() > 0, 10.0)
        clock = rig.get_clock()
        rig.sample(clock.now().nanoseconds + 3600 * 10**9, (0.1, 0.2), (0.0, 0.0))
        assert spin_until(ex, lambda: ctl.counters['samples_dropped'] == 1, 5.0)
        assert 'from the clock' in ctl.counters['last_drop_reason']
        timer = rig.create_timer(0.002, lambda: rig.sample(clock.now().nanoseconds,
                                                           (0.1, 0.2), (0.0, 0.0)))
        assert spin_until(ex, lambda: len(rig.cmds) > 20, 10.0)
        timer.cancel()
        assert ctl.counters['samples_dropped'] == 1 and ctl.counters['samples'] > 5


def test_sample_far_from_the_clock_is_not_predicted_from():
    with ros_context() as (ctx, ex):
        # wall clock: a stamp of 3 s is decades old (the stamp bound off: the predictor's own
        # horizon check is what is tested)
        ctl = ControllerNode(context=ctx, parameter_overrides=_params(max_stamp_offset=1e10, max_future_stamp=1e10))
        rig = Rig(ctx)
        ex.add_node(ctl)
        ex.add_node(rig)
        assert spin_until(ex, lambda: rig.pub.get_subscription_count() > 0, 10.0)
        rig.sample(3_000_000_000, (0.1, 0.2), (0.0, 0.0))
        assert spin_until(ex, lambda: ctl.counters['horizon_rejected'] > 5, 5.0)
        assert rig.cmds == []


def test_a_restarted_controller_joins_the_plant_time_not_its_first_sample():
    """time_origin < 0: the plant's announced origin, whenever the controller starts."""
    from manip_plant.plant_node import PlantNode
    with ros_context() as (ctx, ex):
        plant = PlantNode(context=ctx)
        ex.add_node(plant)
        spin_until(ex, lambda: False, 0.3)  # the plant has been running before the restart
        ctl = ControllerNode(context=ctx, parameter_overrides=_params(time_origin=-1.0))
        ex.add_node(ctl)
        assert spin_until(ex, lambda: ctl.runtime.origin_announced, 5.0)
        assert ctl.runtime.origin == plant.start_stamp_ns * 1e-9
