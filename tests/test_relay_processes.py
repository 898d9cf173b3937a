"""Plant and relay as separate processes from the install space; a subscriber in this one."""
from __future__ import annotations

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from ftc_common.stamps import stamp_to_ns
from ftc_common.testing import NodeProcess, ros_context, spin_until

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def test_plant_and_relay_processes_sim_time():
    with ros_context() as (ctx, ex), \
            NodeProcess('manip_plant', 'plant_node', {'sim_time': True, 'real_time_factor': 0.5,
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
        # the last 1000: the probe's own start-up backlog is behind it
        d = np.array([recv - stamp_to_ns(m.header.stamp) for recv, m in delayed[-1000:]]) * 1e-9
        # Three processes on two cores: the probe reads its own sim clock (from its own /clock
        # subscription) when its callback runs, so each figure is off by a few steps either
        # way; the per-message bound of one sample is checked in lockstep in the relay's tests.
        assert abs(np.median(d) - 0.25) < 5e-3 and d.min() >= 0.25 - 3e-3
