# The robustness campaign: for which delays and jitters does each controller hold the
# arm through fault case 3, on its own observer's estimate and on the true fault?
#   ftc-sim campaign share/ftc_analysis/campaigns/robustness.yaml --workers 2
# 3 controllers x 2 fault estimate sources x 84 seeded draws of (td, jitter) = 504 points of
# 100 s at 1 kHz. td is drawn from 0.1 s up: the delay model needs jitter <= td.
name: robustness
scenario:
  plant: {fault_case: 3, fault_case3_form: printed}
  observer: {design: certified, jump_detection: true}
set: {duration: 100.0}
grid:
  controller:
    - {controller.type: pdsmc, controller.delay_compensation: predictor}
    - {controller.type: pd_comp, controller.delay_compensation: predictor}
    - {controller.type: pdsmc, controller.delay_compensation: none}
  fault_estimate: [observer, oracle]
random:
  count: 84
  seed: 15
  keys:
    network.delay: {uniform: [0.1, 1.5]}
    network.jitter: {uniform: [0.0, 0.1]}
map: {x: network.delay, y: network.jitter}
