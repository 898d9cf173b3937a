recorder:
  ros__parameters:
    topics: ['']
    output: ''
    qos_depth: 1000
    discovery_period: 0.2
    flush_period: 1.0
    diagnostics_period: 1.0
