# Generated from netdelay_relay/params.py by `ftc-params --write`; edit the spec, not this file.
# Every parameter at its default.
relay:
  ros__parameters:
    input_topic: /joint_states
    output_topic: /joint_states_delayed
    message_type: ''
    delay: 0.5
    jitter: 0.0
    drop_probability: 0.0
    preserve_order: true
    expected_rate: 1000.0
    max_queue: 0
    seed: 0
    use_wall_clock: false
    reference_time: arrival
    lockstep: false
    qos_depth: 5000
    diagnostics_period: 1.0
