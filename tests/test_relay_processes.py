"""Plant and relay as separate processes from the install space; a subscriber in this one."""
from __future__ import annotations


import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from ftc_common.stamps import stamp_to_ns
from ftc_common.testing import NodeProcess, ros_context, spin_until

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def test_plant_and_relay_processes_sim_time():
    # a quarter of real time: the plant's clock does not wait for the probe, which a starved
    # machine once let fall more than the writers' 5 s history behind at half
    with ros_context() as (ctx, ex), \
            NodeProcess('manip_plant', 'plant_node', {'sim_time': True, 'real_time_factor': 0.25,
                                                      'initial_velocity': [0.2, 0.1]}) as plant, \
            NodeProcess('netdelay_relay', 'relay_node', {'use_sim_time': True, 'delay': 0.25,
                                                         'message_type':
                                                         'sensor_msgs/msg/JointState'}) as relay:
        node = Node('probe', context=ctx,
                    parameter_overrides=[Parameter('use_sim_time', value=True)])
        raw, delayed = {}, []
        first_raw = []

        def on_raw(m):
            ns = stamp_to_ns(m.header.stamp)
            raw[ns] = m
            if not first_raw:
                first_raw.append(ns)
        node.create_subscription(JointState, '/joint_states', on_raw, QOS)
        node.create_subscription(JointState, '/joint_states_delayed', lambda m: delayed.append(
            (node.get_clock().now().nanoseconds, m)), QOS)
        relay_status = {}

        def on_diagnostics(msg):
            for st in msg.status:
                if st.name.startswith('netdelay_relay'):
                    relay_status.update({kv.key: kv.value for kv in st.values})
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
        ex.add_node(node)
        # the probe may join /joint_states after the relay did: count only what it saw twice
        ok = spin_until(ex, lambda: len(delayed) >= 1500 and first_raw and stamp_to_ns(
            delayed[-1][1].header.stamp) - first_raw[0] > 1_200_000_000, 90.0)
        assert ok, f'{len(delayed)} delayed samples\n{plant.output()}\n{relay.output()}'
        stamps = np.array([stamp_to_ns(m.header.stamp) for _, m in delayed])
        assert np.all(np.diff(stamps) == 1_000_000), 'a delayed sample was lost or reordered'
        both = [(m, raw[stamp_to_ns(m.header.stamp)]) for _, m in delayed
                if stamp_to_ns(m.header.stamp) in raw]
        assert len(both) > 1000
        for m, o in both:
            assert (m.position, m.velocity, m.effort) == (o.position, o.velocity, o.effort)
        # the delay from the relay's own record of its releases (on /diagnostics): nothing went
        # out before its release time; how late the probe reads its own sim clock is no part
        # of the claim, only printed
        # its /diagnostics come once a second of sim time: a liveness bound, as above (a
        # starved plant, beside a wall-clock test and a CPU hog, once took over 10 s wall)
        assert spin_until(ex, lambda: int(relay_status.get('released', 0)) >= 1500, 90.0), \
            relay_status
        assert float(relay_status['delay']) == 0.25
        assert float(relay_status['release_late_min_s']) >= -1e-9, relay_status
        assert int(relay_status['dropped_by_bound']) == 0 and int(relay_status['bad_messages']) == 0
        d = np.array([recv - stamp_to_ns(m.header.stamp) for recv, m in delayed[-1000:]]) * 1e-9
        print(f'\nprobe: stamp to receive on its sim clock, median {np.median(d):.4f} s; relay '
              f"released up to {float(relay_status['release_late_max_s']) * 1e3:.2f} ms late")


def test_a_stopped_relay_sends_what_it_holds_at_its_times():
    """SIGINT to a wall-clock relay (td = 0.5 s) right after the last of 40 samples: it
    still releases every one, none before its time, then exits 0 (a normal shutdown loses
    no message it took)."""
    import signal
    import time

    with ros_context() as (ctx, ex), \
            NodeProcess('netdelay_relay', 'relay_node', {'delay': 0.5, 'message_type':
                                                         'sensor_msgs/msg/JointState'}) as relay:
        node = Node('probe', context=ctx)
        pub = node.create_publisher(JointState, '/joint_states', QOS)
        got = []
        node.create_subscription(JointState, '/joint_states_delayed',
                                 lambda m: got.append((time.monotonic(), m)), QOS)
        ex.add_node(node)
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0
                          and node.count_publishers('/joint_states_delayed') > 0, 60.0), \
            relay.output()
        spin_until(ex, lambda: False, 0.5)  # both ends matched, and settled
        sent = {}
        for k in range(40):
            msg = JointState(name=['joint1', 'joint2'], position=[0.0, 0.0],
                             velocity=[0.0, 0.0], effort=[0.0, 0.0])
            msg.header.stamp.sec, msg.header.stamp.nanosec = 1, k
            sent[k] = time.monotonic()
            pub.publish(msg)
            spin_until(ex, lambda: False, 0.005)
        relay.proc.send_signal(signal.SIGINT)
        assert spin_until(ex, lambda: len(got) == 40, 10.0), (len(got), relay.output())
        assert relay.proc.wait(10.0) == 0, relay.output()
        assert sorted(m.header.stamp.nanosec for _, m in got) == list(range(40))
        early = [t - sent[m.header.stamp.nanosec] for t, m in got]
        assert min(early) >= 0.5 - 1e-3, min(early)  # each released at its time, none early
