fault_observer:
  ros__parameters:
    gains_source: paper
    gamma_a: 1000.0
    fmax: 50.0
    detection_threshold: 1.0
    detection_hold_time: 0.1
    lmi_gamma: 0.5
    max_substep: 0.001
    input_step: 0.001
    fault_distribution: [1.0, 1.0]
