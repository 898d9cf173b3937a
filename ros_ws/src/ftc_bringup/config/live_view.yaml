# Generated from ftc_bringup/live_view_params.py by `ftc-params --write`; edit the spec, not this file.
# Every parameter at its default.
live_view:
  ros__parameters:
    host: '127.0.0.1'
    port: 8765
    topics: ['']
    max_rate: 50.0
    topic_max_rates: ['']
    sim_time: false
    qos_depth: 100
    message_backlog: 1024
    discovery_period: 0.5
    diagnostics_period: 1.0
    robot: ''
    robot_link_lengths: [1.0, 0.8]
    robot_joint_states: /joint_states
    robot_joint_names: [joint1, joint2]
    robot_ghost: true
    trajectory_amplitude: [5.4, 3.6]
    trajectory_omega: [0.3, 0.2]
