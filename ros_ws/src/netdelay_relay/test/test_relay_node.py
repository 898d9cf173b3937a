"""relay_node in an rclpy executor with the plant or a test publisher, over DDS."""
from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftc_common.qos import LOSSLESS_QOS
from ftc_common.stamps import ns_to_stamp, stamp_to_ns
from ftc_common.testing import params as _params
from ftc_common.testing import ros_context, spin_until
from manip_plant.plant_node import PlantNode
from netdelay_relay.relay_node import RelayNode
from netdelay_relay.runtime import cdr_header_stamp

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)



class Sink(Node):
    """Records (receive time on its own clock [ns], message) for a topic: every message
    (KEEP_ALL), however long the one-thread executor of a test stalls."""

    def __init__(self, context, topic, msg_type=JointState, name='sink', sim_time=False):
        super().__init__(name, context=context, parameter_overrides=_params(
            use_sim_time=sim_time))
        self.got: list[tuple[int, object]] = []
        self.create_subscription(msg_type, topic, lambda m: self.got.append(
            (self.get_clock().now().nanoseconds, m)), LOSSLESS_QOS)


def test_plant_through_relay_in_sim_time_delay_is_td_and_content_unchanged():
    """On the plant's sim clock: each sample's release time is its arrival on the relay's
    clock plus td, nothing goes out before it (the relay's own record of its releases), and
    what goes out is the plant's sample, stamp and content, in order, none lost. When a sink
    reads its clock is no part of the claim (one executor runs all four nodes here)."""
    with ros_context() as (ctx, ex):
        # the plant's clock does not wait for the executor that runs all four nodes: at half
        # of real time a starved machine let it run 5 s (its writers' history) ahead of the
        # sinks once; a quarter leaves twice that margin
        plant = PlantNode(context=ctx, parameter_overrides=_params(
            sim_time=True, real_time_factor=0.25, initial_velocity=[0.3, -0.2]))
        relay = RelayNode(context=ctx, parameter_overrides=_params(
            use_sim_time=True, delay=0.5, message_type='sensor_msgs/msg/JointState'))
        raw = Sink(ctx, '/joint_states', name='raw', sim_time=True)
        delayed = Sink(ctx, '/joint_states_delayed', name='delayed', sim_time=True)
        held = []  # (arrival, release) [s] as the relay's delay line computed them
        push = relay.line.push
        relay.line.push = lambda item, t: held.append((t, push(item, t))) or held[-1][1]
        for n in (plant, relay, raw, delayed):
            ex.add_node(n)
        assert spin_until(ex, lambda: len(delayed.got) >= 1000, 60.0)
        by_stamp = {stamp_to_ns(m.header.stamp): m for _, m in raw.got}
        for _, m in delayed.got:
            original = by_stamp[stamp_to_ns(m.header.stamp)]  # the stamp is the original one
            assert (m.name, m.position, m.velocity, m.effort) == (
                original.name, original.position, original.velocity, original.effort)
        arrival, release = np.array(held).T
        assert np.all(np.abs(release - arrival - 0.5) <= 1e-9)
        c = relay.line.counters
        assert c.released >= len(delayed.got) and c.release_late_min >= -1e-9, c
        stamps = [stamp_to_ns(m.header.stamp) for _, m in delayed.got]
        assert np.all(np.diff(stamps) == 1_000_000), 'lost or reordered'


def test_delay_equals_td_within_one_sample_in_lockstep_sim_time():
    from rosgraph_msgs.msg import Clock as ClockMsg
    with ros_context() as (ctx, ex):
        relay = RelayNode(context=ctx, parameter_overrides=_params(
            use_sim_time=True, delay=0.5, input_topic='/a', output_topic='/a_delayed',
            message_type='sensor_msgs/msg/JointState'))
        src = Node('clock_source', context=ctx)
        clock_pub = src.create_publisher(ClockMsg, '/clock', 10)
        js_pub = src.create_publisher(JointState, '/a', QOS)
        sink = Sink(ctx, '/a_delayed', sim_time=True)
        for n in (relay, src, sink):
            ex.add_node(n)
        assert spin_until(ex, lambda: js_pub.get_subscription_count() > 0
                          and relay._pub.get_subscription_count() > 0
                          and clock_pub.get_subscription_count() >= 2, 10.0)
        h = 1_000_000
        t0 = 10_000_000_000
        for k in range(1500):
            t = t0 + k * h
            clock_pub.publish(ClockMsg(clock=ns_to_stamp(t)))
            msg = JointState(position=[float(k)])
            msg.header.stamp = ns_to_stamp(t)
            js_pub.publish(msg)
            # sim time stands still until the relay and the sink have caught up with step k
            assert spin_until(ex, lambda: relay.line.counters.received == k + 1
                              and relay.get_clock().now().nanoseconds == t
                              and sink.get_clock().now().nanoseconds == t
                              and relay.line.counters.released == len(sink.got), 5.0), k
        assert len(sink.got) >= 1500 - 501
        delays = np.array([(recv - stamp_to_ns(m.header.stamp)) for recv, m in sink.got])
        assert np.all(np.abs(delays - 500 * h) <= h), (delays.min(), delays.max())
        assert [m.position[0] for _, m in sink.got] == list(range(len(sink.got)))


@pytest.mark.parametrize('lockstep', [False, True])
@pytest.mark.parametrize('delay_steps', [0, 100])
def test_sample_due_at_the_current_tick_is_released_without_another_tick(delay_steps,
                                                                          lockstep):
    """Sim time: /clock stands at t until the loop answers, so a sample due at t (delay 0, or a
    stamp t - td arriving late) must go out at once, not when the clock next moves. In
    lockstep the relay reads no /clock at all: the sample stamped t is the tick t."""
    from rosgraph_msgs.msg import Clock as ClockMsg
    h = 5_000_000
    with ros_context() as (ctx, ex):
        relay = RelayNode(context=ctx, parameter_overrides=_params(
            use_sim_time=True, delay=delay_steps * h * 1e-9, input_topic='/a',
            output_topic='/a_delayed', message_type='sensor_msgs/msg/JointState',
            reference_time='header_stamp', lockstep=lockstep))
        src = Node('clock_source', context=ctx)
        clock_pub = src.create_publisher(ClockMsg, '/clock', 10)
        js_pub = src.create_publisher(JointState, '/a', QOS)
        sink = Sink(ctx, '/a_delayed')
        ready = []
        if lockstep:
            from ftc_common.lockstep import subscribe_ready
            subscribe_ready(src, lambda k, through: ready.append((k, through)))
        for n in (relay, src, sink):
            ex.add_node(n)
        assert spin_until(ex, lambda: js_pub.get_subscription_count() > 0
                          and relay._pub.get_subscription_count() > 0
                          and clock_pub.get_subscription_count() >= 1
                          and (not lockstep or relay._ready._pub.get_subscription_count()),
                          10.0)
        for k in range(300):
            t = k * h
            if not lockstep:
                clock_pub.publish(ClockMsg(clock=ns_to_stamp(t)))
                assert spin_until(ex, lambda: round(relay._now() * 1e9) == t, 5.0), (
                    k, relay._now())
            msg = JointState(position=[float(k)])
            msg.header.stamp = ns_to_stamp(t)
            js_pub.publish(msg)
            due = k - delay_steps + 1  # samples 0 .. k - delay_steps are due at t
            assert spin_until(ex, lambda: len(sink.got) == max(due, 0), 5.0), (k, len(sink.got))
            if lockstep:  # one ready(k) per tick, naming the newest stamp out
                assert spin_until(ex, lambda: len(ready) == k + 1, 5.0), (k, ready[-3:])
                assert ready[k] == (t, (due - 1) * h if due > 0 else -1), (k, ready[k])
        assert [m.position[0] for _, m in sink.got] == list(range(300 - delay_steps))


class Source(Node):
    def __init__(self, context, depth=1000):
        super().__init__('source', context=context)
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        self.js = self.create_publisher(JointState, '/a', qos)
        self.arr = self.create_publisher(Float64MultiArray, '/b', qos)


def test_nothing_lost_over_thousands_and_stamp_kept():
    with ros_context() as (ctx, ex):
        relay = RelayNode(context=ctx, parameter_overrides=_params(
            input_topic='/a', output_topic='/a_delayed', delay=0.2, diagnostics_period=0.2,
            qos_depth=10000))
        # Reliable history deep enough for everything in flight: in this one-thread test a
        # stall of the executor must not let a KEEP_LAST queue overwrite a sample.
        src = Source(ctx, depth=10000)
        sink = Sink(ctx, '/a_delayed')
        diag = []
        src.create_subscription(DiagnosticArray, '/diagnostics', diag.append, 10)
        for n in (relay, src, sink):
            ex.add_node(n)
        # the type comes from the graph once /a has a publisher
        assert spin_until(ex, lambda: relay.connected, 10.0)
        assert spin_until(ex, lambda: src.js.get_subscription_count() > 0
                          and relay._pub.get_subscription_count() > 0, 10.0)
        n = 2000
        sent = [0]

        def burst():  # 1 message per 1 ms tick, the plant's rate
            for _ in range(1):
                k = sent[0]
                if k < n:
                    msg = JointState(position=[float(k)])
                    msg.header.stamp = ns_to_stamp(1_000_000 * k + 7)
                    src.js.publish(msg)
                    sent[0] += 1
        src.create_timer(0.001, burst)
        assert spin_until(ex, lambda: len(sink.got) == n, 60.0), len(sink.got)
        assert [m.position[0] for _, m in sink.got] == list(range(n))
        assert all(stamp_to_ns(m.header.stamp) == 1_000_000 * k + 7
                   for k, (_, m) in enumerate(sink.got))
        c = relay.line.counters
        assert (c.received, c.released, c.dropped_by_model, c.dropped_by_bound) == (n, n, 0, 0)
        assert spin_until(ex, lambda: any(kv.key == 'released' and kv.value == str(n)
                                          for d in diag for s in d.status for kv in s.values),
                          5.0)


def test_two_relays_two_topics_two_types():
    with ros_context() as (ctx, ex):
        ra = RelayNode(context=ctx, parameter_overrides=_params(
            input_topic='/a', output_topic='/a_delayed', delay=0.1,
            message_type='sensor_msgs/msg/JointState'))
        rb = Node.__new__(RelayNode)
        RelayNode.__init__(rb, context=ctx, cli_args=['--ros-args', '-r', '__node:=relay_b'],
                           parameter_overrides=_params(
                               input_topic='/b', output_topic='/b_delayed', delay=0.3))
        src = Source(ctx)
        sa = Sink(ctx, '/a_delayed', name='sa')
        sb = Sink(ctx, '/b_delayed', Float64MultiArray, name='sb')
        for n in (ra, rb, src, sa, sb):
            ex.add_node(n)
        assert rb.get_name() == 'relay_b'
        assert spin_until(ex, lambda: rb.connected and ra._pub.get_subscription_count() > 0
                          and src.js.get_subscription_count() > 0
                          and rb._pub.get_subscription_count() > 0
                          and src.arr.get_subscription_count() > 0, 10.0)
        sent_a, sent_b = {}, {}
        clock = src.get_clock()

        def tick():
            k = len(sent_a)
            sent_a[k] = clock.now().nanoseconds
            src.js.publish(JointState(position=[float(k)]))
            sent_b[k] = clock.now().nanoseconds
            src.arr.publish(Float64MultiArray(data=[float(k), -1.0]))
        timer = src.create_timer(0.005, tick)
        assert spin_until(ex, lambda: len(sb.got) >= 200, 20.0)
        timer.cancel()
        da = np.array([(t - sent_a[int(m.position[0])]) * 1e-9 for t, m in sa.got])
        db = np.array([(t - sent_b[int(m.data[0])]) * 1e-9 for t, m in sb.got])
        print(f'\nmedian send-to-receive {np.median(da):.4f} / {np.median(db):.4f} s')
        # wall clock: nothing arrives before td after it was sent, and neither relay released
        # anything before its release time (their own records); how late is the machine's
        assert da.min() >= 0.1 and db.min() >= 0.3
        for relay in (ra, rb):
            assert relay.line.counters.release_late_min >= -1e-9, relay.line.counters
        assert [m.position[0] for _, m in sa.got] == list(range(len(sa.got)))
        assert [list(m.data) for _, m in sb.got] == [[float(k), -1.0] for k in range(len(sb.got))]


def test_invalid_and_runtime_parameters():
    with ros_context() as (ctx, _):
        with pytest.raises(ValueError, match='jitter'):
            RelayNode(context=ctx, parameter_overrides=_params(delay=0.1, jitter=0.2))
        with pytest.raises(ValueError, match='message type'):
            RelayNode(context=ctx, parameter_overrides=_params(message_type='nope/msg/Nope'))
        relay = RelayNode(context=ctx, parameter_overrides=_params(
            message_type='sensor_msgs/msg/JointState'))
        r = relay.set_parameters([Parameter('jitter', value=0.9)])[0]
        assert not r.successful and 'jitter' in r.reason and relay.line.jitter == 0.0
        assert relay.set_parameters([Parameter('delay', value=0.25)])[0].successful
        assert relay.line.delay == 0.25


def test_cdr_header_stamp_parse_matches_serialization():
    from rclpy.serialization import serialize_message
    msg = JointState()
    msg.header.stamp = ns_to_stamp(1_797_000_123_456_789_012)
    assert cdr_header_stamp(serialize_message(msg)) == pytest.approx(1_797_000_123.456789012)
    with pytest.raises(ValueError):
        cdr_header_stamp(b'\x00\x01')


def test_every_live_parameter_takes_effect_at_each_end_of_its_range_or_is_refused():
    """delay, jitter and drop_probability set at run time to each end of their ranges change
    what the relay does with the next messages; beyond them the change is refused with the
    reason and nothing changes."""
    from netdelay_relay.params import SPEC
    assert {p.name for p in SPEC if not p.read_only} == {'delay', 'jitter', 'drop_probability'}
    with ros_context() as (ctx, ex):
        relay = RelayNode(context=ctx, parameter_overrides=_params(
            input_topic='/a', output_topic='/a_delayed', delay=0.5, preserve_order=False,
            message_type='sensor_msgs/msg/JointState'))
        src, sink = Source(ctx), Sink(ctx, '/a_delayed')
        for n in (relay, src, sink):
            ex.add_node(n)
        assert spin_until(ex, lambda: src.js.get_subscription_count() > 0
                          and relay._pub.get_subscription_count() > 0, 10.0)
        c, sent = relay.line.counters, [0]

        def send(n):
            for _ in range(n):
                msg = JointState(position=[float(sent[0])])
                msg.header.stamp = ns_to_stamp(1_000_000 * sent[0] + 1)
                src.js.publish(msg)
                sent[0] += 1

        def set_(name, value, ok=True):
            r = relay.set_parameters([Parameter(name, value=value)])[0]
            assert r.successful == ok, (name, value, r.reason)
            return r

        # delay at 0: each message out as it arrives
        set_('delay', 0.0)
        send(10)
        assert spin_until(ex, lambda: len(sink.got) == 10, 10.0)
        # drop_probability at 1: every message lost; back at 0: none
        set_('drop_probability', 1.0)
        send(10)
        assert spin_until(ex, lambda: c.dropped_by_model == 10, 10.0)
        set_('drop_probability', 0.0)
        send(10)
        assert spin_until(ex, lambda: len(sink.got) == 20, 10.0) and c.dropped_by_model == 10
        # delay at 3600 s: the next ones held, released an hour after their arrival
        set_('delay', 3600.0)
        t_send = relay.get_clock().now().nanoseconds * 1e-9
        send(1)
        assert spin_until(ex, lambda: len(relay.line) == 1, 10.0)
        spin_until(ex, lambda: False, 0.3)
        t_now = relay.get_clock().now().nanoseconds * 1e-9
        assert len(sink.got) == 20
        assert t_send + 3600.0 <= relay.line.next_release() <= t_now + 3600.0
        # jitter at its largest (= delay): twenty more drawn over [arrival, arrival + 7200 s]
        # (unordered: preserve_order false), the earliest well before the hour
        set_('jitter', 3600.0)
        send(20)
        assert spin_until(ex, lambda: len(relay.line) == 21, 10.0)
        assert relay.line.next_release() < t_now + 3000.0
        # beyond the ranges: refused with the reason, nothing changed
        assert 'jitter' in set_('delay', 1.0, ok=False).reason  # jitter would exceed it
        set_('delay', 3601.0, ok=False)
        set_('drop_probability', 1.5, ok=False)
        set_('jitter', 3600.5, ok=False)
        assert (relay.line.delay, relay.line.jitter, relay.line.drop_probability) == \
            (3600.0, 3600.0, 0.0)
