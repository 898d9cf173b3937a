"""controller_node in an rclpy executor: silence without samples, bad samples, parameters."""
from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftc_common.stamps import ns_to_stamp
from ftc_common.testing import params as _params
from ftc_common.testing import ros_context, spin_until
from ftc_common.qos import LIVE_WRITER_QOS
from ftc_controller.controller_node import ControllerNode
from ftc_controller.params import SPEC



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


# -- every live parameter, at each end of its range -------------------------------------------
LIVE = {p.name for p in SPEC if not p.read_only}


def _live_rig(ctx, ex, **overrides):
    ctl = ControllerNode(context=ctx, parameter_overrides=_params(
        delay_compensation='none', time_origin=-1.0, origin_wait=0.0, **overrides))
    rig = Rig(ctx)
    ex.add_node(ctl)
    ex.add_node(rig)
    assert spin_until(ex, lambda: rig.pub.get_subscription_count() > 0
                      and ctl._pub.get_subscription_count() > 0, 10.0)
    return ctl, rig


def _set(ctl, name, value):
    result = ctl.set_parameters([Parameter(name, value=value)])[0]
    assert result.successful, (name, value, result.reason)
    assert getattr(ctl.runtime, SPEC[name].live) == value  # handed to the runtime


def _now_ns(rig) -> int:
    return rig.get_clock().now().nanoseconds


def _feeding(rig, ex, until, timeout=10.0):
    """Samples at 200 Hz stamped with the clock until `until()` (waited for, not timed: a
    loaded machine ticks less often); returns until()."""
    timer = rig.create_timer(0.005, lambda: rig.sample(_now_ns(rig), (0.1, 0.2), (0.0, 0.0)))
    done = spin_until(ex, until, timeout)
    timer.cancel()
    rig.destroy_timer(timer)
    return done


@pytest.mark.wallclock  # staleness is wall time (conftest.py)
def test_every_live_parameter_takes_effect_at_each_end_of_its_range_or_is_refused():
    """Each live parameter set at run time to each end of its documented range changes what
    the node does with the next messages (samples dropped or taken, ticks stale, the
    command); beyond its range, or for a read-only parameter, the change is refused with the
    reason and nothing changes."""
    assert LIVE == {'max_stamp_offset', 'max_future_stamp', 'estimate_timeout',
                    'stale_estimate_policy', 'stale_timeout'}, LIVE  # walk a new one here
    with ros_context() as (ctx, ex):
        ctl, rig = _live_rig(ctx, ex, max_future_stamp=1e10)
        c = ctl.runtime.counters
        # max_stamp_offset: 1e10 takes a sample stamped 1000 s after the epoch; 1e-3 drops
        # one 0.5 s old
        _set(ctl, 'max_stamp_offset', SPEC['max_stamp_offset'].max)
        rig.sample(1000 * 10**9, (0.1, 0.2), (0.0, 0.0))
        assert spin_until(ex, lambda: c.samples == 1, 5.0)
        _set(ctl, 'max_stamp_offset', SPEC['max_stamp_offset'].min)
        rig.sample(_now_ns(rig) - 500_000_000, (0.1, 0.2), (0.0, 0.0))
        assert spin_until(ex, lambda: c.samples_dropped == 1, 5.0) and c.samples == 1
        # max_future_stamp: 1e-6 drops a sample 50 ms ahead; 1e10 takes one 1000 s ahead
        _set(ctl, 'max_stamp_offset', SPEC['max_stamp_offset'].max)
        _set(ctl, 'max_future_stamp', SPEC['max_future_stamp'].min)
        rig.sample(_now_ns(rig) + 50_000_000, (0.1, 0.2), (0.0, 0.0))
        assert spin_until(ex, lambda: c.samples_dropped == 2, 5.0) and c.samples == 1
        _set(ctl, 'max_future_stamp', SPEC['max_future_stamp'].max)
        rig.sample(_now_ns(rig) + 1000 * 10**9, (0.1, 0.2), (0.0, 0.0))
        assert spin_until(ex, lambda: c.samples == 2, 5.0)
        # beyond the range, and a read-only parameter: refused, with the reason
        for name in sorted(LIVE - {'stale_estimate_policy'}):
            result = ctl.set_parameters([Parameter(name, value=SPEC[name].max * 10)])[0]
            assert not result.successful and result.reason, name
        result = ctl.set_parameters([Parameter('stale_estimate_policy', value='forget')])[0]
        assert not result.successful and 'hold' in result.reason, result.reason
        result = ctl.set_parameters([Parameter('control_rate', value=10.0)])[0]
        assert not result.successful and ctl.runtime.params['control_rate'] == 1000.0
    with ros_context() as (ctx, ex):
        ctl, rig = _live_rig(ctx, ex, fault_estimate_source='observer', controller='pd_comp',
                             trajectory_amplitude=[0.0, 0.0])
        c = ctl.runtime.counters
        estimate = rig.create_publisher(JointState, '/fault_observer/fault_estimate',
                                        LIVE_WRITER_QOS)
        # the controller's reader and its liveliness watcher (ftc_common.liveliness)
        assert spin_until(ex, lambda: estimate.get_subscription_count() >= 2, 10.0)
        msg = JointState(name=['joint1', 'joint2'], effort=[13.5, 13.5])
        msg.header.stamp = ns_to_stamp(_now_ns(rig))
        estimate.publish(msg)
        assert spin_until(ex, lambda: ctl.runtime.f_stamp_ns > 0, 5.0)
        # estimate_timeout: at its largest, an estimate never again is never stale
        _set(ctl, 'estimate_timeout', SPEC['estimate_timeout'].max)
        n = c.commands
        assert _feeding(rig, ex, lambda: c.commands > n + 50)
        assert c.stale_estimate_ticks == 0
        # at its smallest it is stale at once; the policy then decides what is compensated
        _set(ctl, 'estimate_timeout', SPEC['estimate_timeout'].min)
        _set(ctl, 'stale_estimate_policy', 'hold')
        stale = c.stale_estimate_ticks
        assert _feeding(rig, ex, lambda: c.stale_estimate_ticks > stale + 20)
        # a reference at rest and the same sample throughout: the commands under the two
        # policies differ by N f exactly (PD + comp is affine in f)
        hold = np.array(rig.cmds[-1])
        _set(ctl, 'stale_estimate_policy', 'zero')
        stale = c.stale_estimate_ticks
        assert _feeding(rig, ex, lambda: c.stale_estimate_ticks > stale + 50)
        spin_until(ex, lambda: False, 0.1)  # the commands in flight: all of the new policy
        step = np.array(rig.cmds[-1]) - hold
        assert np.allclose(np.abs(step), [13.5, 13.5], atol=1e-6), step
        # stale_timeout: at its largest, commands go on after the samples stop; at its
        # smallest (0.1 ms, below the sample period) nearly every tick is stale
        _set(ctl, 'stale_timeout', SPEC['stale_timeout'].max)
        n = len(rig.cmds)
        assert spin_until(ex, lambda: len(rig.cmds) > n + 50, 10.0)
        _set(ctl, 'stale_timeout', SPEC['stale_timeout'].min)
        stale, ticks = c.stale_ticks, c.ticks
        assert _feeding(rig, ex, lambda: c.ticks > ticks + 200)
        assert c.stale_ticks - stale > 0.5 * (c.ticks - ticks), (c.stale_ticks - stale,
                                                                 c.ticks - ticks)
