"""The relay's parameters, once (ftc_common.paramspec). Names follow topic_tools' delay and
throttle nodes (input_topic, output_topic, delay, use_wall_clock)."""
from __future__ import annotations

from ftc_common.paramspec import Param, Spec

REFERENCE_TIMES = ('arrival', 'header_stamp')

SPEC = Spec('relay', (
    Param('input_topic', '/joint_states', 'topic to delay'),
    Param('output_topic', '/joint_states_delayed', 'topic to publish the delayed messages on'),
    Param('message_type', '',
          "e.g. 'sensor_msgs/msg/JointState'; '' = take it from the graph once a publisher of "
          'input_topic appears'),
    Param('delay', 0.5, 'td', 's', 0.0, 3600.0, read_only=False, live='delay'),
    Param('jitter', 0.0, 'bound of the jitter: uniform on [-jitter, jitter], <= delay', 's',
          0.0, 3600.0, read_only=False, live='jitter'),
    Param('drop_probability', 0.0, 'probability that a message is lost', '', 0.0, 1.0,
          read_only=False, live='drop_probability'),
    Param('preserve_order', True, 'jitter never reorders messages'),
    Param('expected_rate', 1000.0, 'input rate that sizes the default max_queue', 'Hz',
          1e-3, 1e6),
    Param('max_queue', 0, 'most messages held; beyond it the oldest is dropped (0 = 2 (delay '
          '+ jitter) expected_rate + 100)', '', 0, 10**8),
    Param('seed', 0, 'seed of jitter and loss', '', 0, 2**31 - 1),
    Param('use_wall_clock', False, 'time the delay on the system clock, not the ROS clock '
          '(which follows /clock under use_sim_time)'),
    Param('reference_time', 'arrival',
          "'arrival': delay from when the relay received it; 'header_stamp': from its header "
          'stamp (deterministic in sim time; the message must start with a std_msgs/Header)',
          choices=REFERENCE_TIMES),
    Param('lockstep', False,
          "sim time: release at each tick of the plant's lockstep (the arrival of its sample "
          'stamped at the tick) and answer ready(k) (ftc_common.lockstep); needs '
          'reference_time header_stamp'),
    Param('qos_depth', 5000, 'depth of the reliable in/out QoS (ftc_common.qos.OUTPUT_DEPTH)',
          '', 1, 100000),
    Param('diagnostics_period', 1.0, '/diagnostics period', 's', 0.01, 3600.0),
))
