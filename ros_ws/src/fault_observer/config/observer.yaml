# Generated from fault_observer/params.py by `ftc-params --write`; edit the spec, not this file.
# Every parameter at its default.
fault_observer:
  ros__parameters:
    design: adaptive
    certified_alpha: 20.0
    certified_bandwidth: 150.0
    gain_scale: 1.0
    jump_detection: false
    jump_min: 6.0
    jump_window: 1
    gains_source: paper
    gamma_a: 1000.0
    fmax: 50.0
    detection_threshold: 1.0
    detection_hold_time: 0.1
    lmi_gamma: 0.5
    max_substep: 0.001
    input_step: 0.001
    max_stamp_offset: 10.0
    max_future_stamp: 0.1
    lockstep: false
    fault_distribution: [1.0, 1.0]
    joint_names: [joint1, joint2]
    model_l1: 1.0
    model_l2: 0.8
    model_m1: 1.0
    model_m2: 1.0
    model_gravity: 9.81
    model_coulomb_velocity: 0.01
    model_viscous_friction: [0.0, 0.0]
    model_coulomb_friction: [0.0, 0.0]
    learn_model: false
    identification.lam: 3.0
    identification.theta_drift: 0.0003
    identification.fault_drift: 0.1
    identification.noise: 0.2
    identification.max_relative_std: 1000.0
    identification.excitation_window: 1.0
    identification.prior: 0.5
    identification.jump_gate: 25.0
    identification.jump_std: 20.0
    identification.jump_hold: 1.0
    identification.settled_std: 0.05
    step_window: 1.0
    step_ratio: 0.1
    step_min_torque: 1.0
    step_max_gap: 0.05
    diagnostics_period: 1.0
