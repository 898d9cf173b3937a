# The loop that learns the arm against the one that keeps the nominal model: fault case 3
# (printed), PDSMC + predictor on its own certified observer, the true arm's m2 from 0.7 to
# 1.3 kg against the model's 1 kg, at each delay, with the model fixed and learnt.
#   ftc-sim campaign share/ftc_analysis/campaigns/model_learning.yaml --workers 2
# 7 payload errors x 3 delays x 2 = 42 runs of 100 s at 200 Hz (the learning ones run in the
# interpreted loop: about 15 min on two cores).
name: model_learning
scenario:
  rates: {physics: 1000.0, publish: 200.0, control: 200.0}
  plant: {fault_case: 3, fault_case3_form: printed}
  controller: {type: pdsmc, delay_compensation: predictor}
  observer: {design: certified, jump_detection: true}
  fault_estimate: observer
set: {duration: 100.0}
grid:
  plant.arm.m2: [0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3]
  network.delay: [0.0, 0.25, 0.5]
  model.learn: [false, true]
map: {x: plant.arm.m2, y: network.delay}
