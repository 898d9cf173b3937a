"""observer_node in an rclpy executor, fed a recorded closed-loop run as delayed samples."""
from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from fault_observer.observer_node import ObserverNode
from ftc_common.qos import STATE_QOS
from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate
from ftc_common.stamps import ns_to_stamp, stamp_to_ns
from ftc_common.testing import ros_context, spin_until


def test_estimate_is_stamped_with_the_sample_and_converges():
    run = simulate(from_dict({'duration': 6.0, 'network': {'delay': 0.0},
                              'plant': {'fault_case': 1, 'fault_time_shift': -28.0},
                              'controller': {'delay_compensation': 'none'}}))
    with ros_context() as (ctx, ex):
        # synthetic stamps from 1 s on against the wall clock: no stamp bound here
        obs = ObserverNode(context=ctx, parameter_overrides=[Parameter('max_stamp_offset',
                                                                        value=0.0)])
        src = Node('src', context=ctx)
        pub = src.create_publisher(JointState, '/joint_states_delayed', STATE_QOS)
        est = []
        src.create_subscription(JointState, '/fault_observer/fault_estimate', est.append,
                                STATE_QOS)
        ex.add_node(obs)
        ex.add_node(src)
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0, 10.0)
        t0 = 1_000_000_000
        sent = []
        for k, (t, q, dq, u) in enumerate(zip(run.t, run.q, run.dq, run.u)):
            msg = JointState(name=['joint1', 'joint2'], position=list(q), velocity=list(dq),
                             effort=list(u))
            msg.header.stamp = ns_to_stamp(t0 + int(round(t * 1e9)))
            sent.append(stamp_to_ns(msg.header.stamp))
            pub.publish(msg)
            if k % 20 == 0:
                spin_until(ex, lambda: len(est) >= k - 100, 5.0)
        bad = JointState(name=['joint1', 'joint2'], position=[math.nan, 0.0],
                         velocity=[0.0, 0.0], effort=[0.0, 0.0])
        bad.header.stamp = ns_to_stamp(sent[-1] + 1_000_000)
        pub.publish(bad)
        assert spin_until(ex, lambda: len(est) == len(sent)
                          and obs.counters['dropped'] == 1, 20.0)
        assert [stamp_to_ns(m.header.stamp) for m in est] == sent
        assert est[-1].name == ['joint1', 'joint2']
        # effort = N f_hat with N = [1, 1]; the 13.5 N m fault is on from t = 2 s
        assert est[-1].effort[0] == est[-1].effort[1] == pytest.approx(13.5, abs=0.135)
        # position = the residual q - q_hat of the observer, the node's own
        assert list(est[-1].position) == list(obs.observer.residual)
        assert 0.0 < np.max(np.abs(est[-1].position)) < 1e-3
        # onset in sample time: stamps start at t0 = 1 s, the fault at 2 s of run time
        assert obs.observer.detection.first_onset == pytest.approx(3.0, abs=0.2)


def test_bad_gain_source_rejected():
    with ros_context() as (ctx, _):
        with pytest.raises(ValueError, match='cannot read gains'):
            ObserverNode(context=ctx, parameter_overrides=[
                Parameter('gains_source', value='/nonexistent/gains.yaml')])
