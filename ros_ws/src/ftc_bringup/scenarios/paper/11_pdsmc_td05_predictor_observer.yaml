# The paper's whole scheme: fault case 3 (printed), PDSMC compensating with the observer's
# estimate (delayed frame, carried across td by its slope), td = 0.5 s, predictor.
name: pdsmc_td05_predictor_observer
duration: 100.0
rates: {physics: 1000.0, publish: 200.0, control: 200.0}
fault_estimate: observer
observer: {gains: paper}
plant: {fault_case: 3, fault_case3_form: printed}
network: {delay: 0.5}
controller: {type: pdsmc, feedforward: corrected, delay_compensation: predictor}
