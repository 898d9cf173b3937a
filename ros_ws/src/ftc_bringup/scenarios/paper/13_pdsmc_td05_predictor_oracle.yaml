# Reference for Table 1: fault case 3 (printed), pdsmc, td = 0.5 s, predictor, compensating
# the true fault as it happens (no estimator can know this: a reference).
name: pdsmc_td05_predictor_oracle
duration: 100.0
rates: {physics: 1000.0, publish: 200.0, control: 200.0}
fault_estimate: oracle
observer: {design: certified, jump_detection: true}
plant: {fault_case: 3, fault_case3_form: printed}
network: {delay: 0.5}
controller: {type: pdsmc, feedforward: corrected, delay_compensation: predictor}
