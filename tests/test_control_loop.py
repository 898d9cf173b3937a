"""The delayed loop end to end: plant, relay and controller as separate processes in sim time,
observed from this process. The controller uses the plant's true fault (oracle) here; the
observer closes this loop in its own issue."""
from __future__ import annotations

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from ftc_common.stamps import stamp_to_ns
from ftc_common.testing import NodeProcess, ros_context, spin_until
from ftc_controller.controller_node import STATE_QOS
from manip_model import SinusoidalTrajectory


# td = 0: the reference simulation's RMS after 3 s is ~5e-4 rad and the graph stays close.
# td = 0.5 s: the same loop in the reference simulation also gives ~5e-4 rad, but in the graph
# each command lands 1-3 ms after the time the predictor assumes (wall-clock jitter of three
# processes at real-time speed), and the 0.5 s open-loop prediction amplifies that mismatch:
# RMS 0.02-0.46 rad over repeated runs here. The bound checks the loop stays bounded and
# tracks; the gap to the reference simulation is an open problem (see the issue note).
@pytest.mark.parametrize('td,rms_bound,max_bound', [(0.0, 0.02, 0.1), (0.5, 0.6, 2.0)])
def test_pdsmc_with_predictor_tracks_through_the_delay(td, rms_bound, max_bound):
    plant_params = {'sim_time': True, 'real_time_factor': 1.0, 'fault_case': 3,
                    'fault_time_shift': -17.0}  # the ramp starts at t = 3 s
    with ros_context() as (ctx, ex), \
            NodeProcess('manip_plant', 'plant_node', plant_params) as plant, \
            NodeProcess('netdelay_relay', 'relay_node', {
                'use_sim_time': True, 'delay': td,
                'message_type': 'sensor_msgs/msg/JointState'}) as relay, \
            NodeProcess('ftc_controller', 'controller_node', {
                'use_sim_time': True, 'controller': 'pdsmc', 'delay_compensation': 'predictor',
                'fault_estimate_source': 'oracle'}) as ctl:
        node = Node('probe', context=ctx, parameter_overrides=[
            Parameter('use_sim_time', value=True)])
        states = []
        node.create_subscription(JointState, '/joint_states', states.append, STATE_QOS)
        ex.add_node(node)
        done = spin_until(ex, lambda: states and stamp_to_ns(states[-1].header.stamp) > 9e9,
                          60.0)
        logs = f'{plant.output()}\n{relay.output()}\n{ctl.output()}'
        assert done, logs
        t = np.array([stamp_to_ns(m.header.stamp) * 1e-9 for m in states])
        q = np.array([m.position for m in states])
        qd = np.array([SinusoidalTrajectory().sample(ti)[0] for ti in t])
        late = t > 3.0
        e = qd[late] - q[late]
        rms = np.sqrt(np.mean(e ** 2, axis=0))
        assert np.all(rms < rms_bound), (rms, logs)
        assert np.max(np.abs(e)) < max_bound, (np.max(np.abs(e)), logs)
