relay:
  ros__parameters:
    input_topic: /joint_states
    output_topic: /joint_states_delayed
    message_type: sensor_msgs/msg/JointState
    delay: 0.5
    jitter: 0.0
    drop_probability: 0.0
    preserve_order: true
    expected_rate: 1000.0
    max_queue: 0
    seed: 0
    use_wall_clock: false
    reference_time: arrival
