# Reference for Table 1: fault case 3 (printed), pdsmc, td = 0.5 s, predictor, compensating
# the true fault at the time of the newest delayed sample and nothing later: the information
# limit of any estimator on data that arrive td late (a reference).
name: pdsmc_td05_predictor_delayed_oracle
duration: 100.0
rates: {physics: 1000.0, publish: 200.0, control: 200.0}
fault_estimate: delayed_oracle
observer: {design: certified, jump_detection: true}
plant: {fault_case: 3, fault_case3_form: printed}
network: {delay: 0.5}
controller: {type: pdsmc, feedforward: corrected, delay_compensation: predictor}
