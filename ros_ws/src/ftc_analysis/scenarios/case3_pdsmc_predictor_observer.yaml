# The loop closed on its own diagnosis: fault case 3 (printed), PDSMC + predictor at td = 0.5 s,
# 200 Hz samples and control, compensating the certified observer's estimate (jump detection
# on). `ftc-sim sweep-delay --fault-estimates observer,delayed_oracle,oracle` compares it with
# the information limit and the true fault.
name: case3_pdsmc_predictor_observer
duration: 100.0
rates: {physics: 1000.0, publish: 200.0, control: 200.0}
plant: {fault_case: 3, fault_case3_form: printed}
network: {delay: 0.5}
controller: {type: pdsmc, delay_compensation: predictor}
fault_estimate: observer
observer: {design: certified, jump_detection: true}
