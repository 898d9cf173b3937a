plant:
  ros__parameters:
    physics_rate: 1000.0
    publish_rate: 1000.0
    truth_rate: 100.0
    initial_position: [0.0, 0.0]
    initial_velocity: [0.0, 0.0]
    fault_case: 3
    fault_case3_form: printed
    fault_scale: 1.0
    fault_time_shift: 0.0
    fault_distribution: [1.0, 1.0]
    disturbance_bound: 0.0
    effort_limit: 300.0
    command_timeout: 0.1
    timeout_policy: gravity_damping
    timeout_damping: 5.0
    sim_time: false
    real_time_factor: 1.0
    duration: 0.0
