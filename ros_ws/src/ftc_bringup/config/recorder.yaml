# Generated from ftc_bringup/recorder_params.py by `ftc-params --write`; edit the spec, not this file.
# Every parameter at its default.
recorder:
  ros__parameters:
    topics: ['']
    topic_types: ['']
    output: ''
    qos_depth: 1000
    discovery_period: 0.2
    flush_period: 1.0
    lockstep_join: false
    clock_topic: ''
    diagnostics_period: 1.0
