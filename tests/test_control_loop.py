"""The delayed loop end to end: plant, relay and controller as separate processes in sim time,
observed from this process. The controller uses the plant's true fault (oracle) here; the
observer closes this loop in its own issue."""
from __future__ import annotations

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from ftc_common.qos import LOSSLESS_QOS
from ftc_common.stamps import stamp_to_ns
from ftc_common.testing import NodeProcess, ros_context, spin_until
from manip_model import SinusoidalTrajectory

pytestmark = pytest.mark.wallclock  # conftest.py: ahead of the CPU of any test beside it


# td = 0: the reference simulation's RMS after 3 s is ~5e-4 rad and the graph stays close.
# td = 0.5 s, no compensation (the printed scheme): the loop diverges within 2 s, in the
# reference simulation and here.
# td = 0.5 s with the predictor: the reference simulation gives ~5e-4 rad. In the graph each
# command lands some wall-clock latency (0.3-3 ms) after the time the predictor assumes, and
# the 0.5 s open-loop prediction amplifies that mismatch: at real-time speed RMS ranged from
# 0.02 to 1.1 rad over repeated runs; at a quarter of real time (latencies a quarter in sim
# time) it measured 0.006 / 0.008 rad, max 0.03 rad. Hence real_time_factor 0.25 below, for
# td = 0 as well: at half of real time one clean run gave 0.0207 rad (the switching law's
# chattering grows with the command's latency, delay or not).
END_NS = 5_000_000_000  # [ns of plant time]
LOST = 5.0  # [rad]


@pytest.mark.parametrize('td,compensation,rms_bound,max_bound', [
    (0.0, 'predictor', 0.02, 0.1), (0.5, 'predictor', 0.05, 0.2), (0.5, 'none', None, None)])
def test_pdsmc_through_the_delay(td, compensation, rms_bound, max_bound):
    # at a quarter of real time the graph's wall-clock latencies are a quarter in sim time
    plant_params = {'sim_time': True, 'real_time_factor': 0.25,
                    'fault_case': 3,
                    'fault_time_shift': -17.0}  # the ramp starts at t = 3 s
    with ros_context() as (ctx, ex), \
            NodeProcess('manip_plant', 'plant_node', plant_params) as plant, \
            NodeProcess('netdelay_relay', 'relay_node', {
                'use_sim_time': True, 'delay': td,
                'message_type': 'sensor_msgs/msg/JointState'}) as relay, \
            NodeProcess('ftc_controller', 'controller_node', {
                'use_sim_time': True, 'controller': 'pdsmc', 'delay_compensation': compensation,
                'fault_estimate_source': 'oracle'}) as ctl:
        node = Node('probe', context=ctx, parameter_overrides=[
            Parameter('use_sim_time', value=True)])
        states = []
        node.create_subscription(JointState, '/joint_states', states.append, LOSSLESS_QOS)
        ex.add_node(node)
        traj = SinusoidalTrajectory()

        def lost(m) -> bool:
            return bool(np.max(np.abs(traj.sample(stamp_to_ns(m.header.stamp) * 1e-9)[0]
                                      - np.asarray(m.position[:2]))) > LOST)

        # 2 s of the ramp; the uncompensated loop stops once it has lost the trajectory
        done = spin_until(ex, lambda: states and (
            stamp_to_ns(states[-1].header.stamp) > END_NS
            or (max_bound is None and lost(states[-1]))), 90.0)
        logs = f'{plant.output()}\n{relay.output()}\n{ctl.output()}'
        assert done, logs
        t = np.array([stamp_to_ns(m.header.stamp) * 1e-9 for m in states])
        q = np.array([m.position for m in states])
        q_des = np.array([traj.sample(ti)[0] for ti in t])
        if max_bound is None:  # it may lose it before the ramp
            assert np.max(np.abs(q_des - q)) > LOST, 'the uncompensated loop should lose it'
            return
        late = t > 3.0
        e = q_des[late] - q[late]
        rms = np.sqrt(np.mean(e ** 2, axis=0))
        worst = np.max(np.abs(e))
        assert worst < max_bound, (worst, logs)
        if rms_bound is not None:
            assert np.all(rms < rms_bound), (rms, logs)
