# Generated from manip_plant/params.py by `ftc-params --write`; edit the spec, not this file.
# Every parameter at its default.
plant:
  ros__parameters:
    physics_rate: 1000.0
    publish_rate: 1000.0
    truth_rate: 100.0
    initial_position: [0.0, 0.0]
    initial_velocity: [0.0, 0.0]
    l1: 1.0
    l2: 0.8
    m1: 1.0
    m2: 1.0
    gravity: 9.81
    viscous_friction: [0.0, 0.0]
    coulomb_friction: [0.0, 0.0]
    coulomb_velocity: 0.01
    payload_mass: 0.0
    payload_time: 0.0
    position_resolution: 0.0
    velocity_noise: 0.0
    sensor_seed: 0
    fault_case: 0
    fault_case3_form: printed
    fault_scale: 1.0
    fault_time_shift: 0.0
    fault_distribution: [1.0, 1.0]
    disturbance_bound: 0.0
    disturbance_seed: 0
    effort_limit: 300.0
    command_limit: 10000.0
    command_timeout: 0.1
    command_rate: 0.0
    timed_commands: false
    command_transit: 0.0005
    timeout_policy: gravity_damping
    timeout_damping: 5.0
    timeout_stiffness: 100.0
    wait_for_controller: false
    sim_time: false
    real_time_factor: 1.0
    duration: 0.0
    lockstep: false
    lockstep_participants: [ftc_controller]
    lockstep_settle: 1.0
    safety_velocity_limit: 0.0
    progress_period: 0.0
    run_status_file: ''
    joint_names: [joint1, joint2]
    diagnostics_period: 1.0
