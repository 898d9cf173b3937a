# The real arm against the model: how far does the loop hold fault case 3 when the true arm's
# payload m2 differs from the model's (1 kg), at each delay, on its own observer's estimate and
# on the true fault (at once, and as the delayed oracle: the information limit)?
#   ftc-sim campaign share/ftc_analysis/campaigns/model_error.yaml --workers 2
# 7 payload errors x 3 delays x 3 fault estimate sources = 63 runs of 100 s at 200 Hz.
name: model_error
scenario:
  rates: {physics: 1000.0, publish: 200.0, control: 200.0}
  plant: {fault_case: 3, fault_case3_form: printed}
  controller: {type: pdsmc, delay_compensation: predictor}
  observer: {design: certified, jump_detection: true}
set: {duration: 100.0}
grid:
  plant.arm.m2: [0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3]
  network.delay: [0.0, 0.25, 0.5]
  fault_estimate: [oracle, delayed_oracle, observer]
map: {x: plant.arm.m2, y: network.delay}
