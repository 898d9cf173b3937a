# The real arm: joint friction and noisy sensors the model does not hold, beside a payload
# error, on fault case 3 (printed), PDSMC + predictor. For each: the true fault at once, the
# true fault td late (the information limit), the loop's own certified observer with the
# model fixed at the paper's arm, and the same loop learning the arm (model.learn).
#   ftc-sim campaign share/ftc_analysis/campaigns/real_arm.yaml --workers 2
# 3 imperfections x 3 payloads x 3 delays x 4 estimates = 108 runs of 100 s at 200 Hz (the 27
# learning ones in the interpreted loop: about 6 min on two cores).
# With noisy velocities the observer runs its noise settings (docs/real_arm.md): the jump
# detector's window of 10 samples, and the certified design at alpha 5 1/s, bandwidth 20 1/s.
name: real_arm
scenario:
  rates: {physics: 1000.0, publish: 200.0, control: 200.0}
  plant: {fault_case: 3, fault_case3_form: printed}
  controller: {type: pdsmc, delay_compensation: predictor}
  observer: {design: certified, jump_detection: true}
set: {duration: 100.0}
grid:
  imperfection:
    - {label: friction, plant.friction.viscous: [0.5, 0.5], plant.friction.coulomb: [1.0, 1.0]}
    - {label: noise, plant.sensors.position_resolution: 9.587379924285257e-05,
       plant.sensors.velocity_noise: 0.01, observer.jump_window: 10,
       observer.certified_alpha: 5.0, observer.certified_bandwidth: 20.0}
    - {label: friction and noise, plant.friction.viscous: [0.5, 0.5],
       plant.friction.coulomb: [1.0, 1.0],
       plant.sensors.position_resolution: 9.587379924285257e-05,
       plant.sensors.velocity_noise: 0.01, observer.jump_window: 10,
       observer.certified_alpha: 5.0, observer.certified_bandwidth: 20.0}
  plant.arm.m2: [0.7, 1.0, 1.3]
  network.delay: [0.0, 0.25, 0.5]
  estimate:
    - {label: true fault, fault_estimate: oracle}
    - {label: 'true fault, td late', fault_estimate: delayed_oracle}
    - {label: 'own observer, fixed model', fault_estimate: observer}
    - {label: 'own observer, learnt', fault_estimate: observer, model.learn: true}
map: {x: plant.arm.m2, y: network.delay}
