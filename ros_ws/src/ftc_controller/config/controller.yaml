# Generated from ftc_controller/params.py by `ftc-params --write`; edit the spec, not this file.
# Every parameter at its default.
ftc_controller:
  ros__parameters:
    controller: pdsmc
    feedforward: corrected
    fault_compensation: true
    delay_compensation: predictor
    predictor: incremental
    command_latency: 0.001
    command_grid: false
    command_transit: 0.0005
    timed_commands: false
    control_rate: 1000.0
    predictor_step: 0.001
    fault_extrapolation: true
    fault_rate_window: 0.5
    fault_rate_limit: 5.0
    fault_jump_threshold: 1.0
    lockstep: false
    lockstep_timeout: 5.0
    effort_limit: 300.0
    divergence_threshold: 0.0
    divergence_grace: 0.0
    rejoin_time: 0.0
    max_horizon: 2.0
    max_stamp_offset: 10.0
    origin_wait: 2.0
    max_future_stamp: 0.1
    estimate_timeout: 0.5
    stale_estimate_policy: hold
    stale_carry_bound: 5.0
    stale_hold_time: 30.0
    stale_decay_time: 30.0
    estimate_takeover_tolerance: 1.0
    estimate_takeover_wait: 5.0
    estimate_takeover_time: 2.0
    stale_timeout: 0.1
    fault_estimate_source: zero
    time_origin: 0.0
    trajectory_amplitude: [5.4, 3.6]
    trajectory_omega: [0.3, 0.2]
    fault_distribution: [1.0, 1.0]
    joint_names: [joint1, joint2]
    input_topic: /joint_states_delayed
    model_l1: 1.0
    model_l2: 0.8
    model_m1: 1.0
    model_m2: 1.0
    model_gravity: 9.81
    model_coulomb_velocity: 0.01
    model_viscous_friction: [0.0, 0.0]
    model_coulomb_friction: [0.0, 0.0]
    model_source: parameters
    diagnostics_period: 1.0
    pd_comp.KP: [30.0, 30.0]
    pd_comp.KD: [20.0, 20.0]
    pd_comp.Kk: [15.0, 15.0]
    pdsmc.KP: [20.0, 30.0]
    pdsmc.KD: [5.0, 10.0]
    pdsmc.c: [3.0, 3.0]
    pdsmc.Ks: [3.0, 5.0]
