ftc_controller:
  ros__parameters:
    controller: pdsmc
    feedforward: corrected
    fault_compensation: true
    delay_compensation: predictor
    predictor: incremental
    command_latency: 0.001
    control_rate: 1000.0
    stale_timeout: 0.1
    fault_estimate_source: zero
    time_origin: 0.0
    input_topic: /joint_states_delayed
    trajectory_amplitude: [5.4, 3.6]
    trajectory_omega: [0.3, 0.2]
    fault_distribution: [1.0, 1.0]
    pdsmc.KP: [20.0, 30.0]
    pdsmc.KD: [5.0, 10.0]
    pdsmc.c: [3.0, 3.0]
    pdsmc.Ks: [3.0, 5.0]
