# The paper's own observer (5) + (10), gains of section 5.1, Gamma_a 1000, compensating its
# estimate: fault case 3 (printed), PDSMC, td = 0.5 s, predictor (for comparison with the
# certified design of the other runs).
name: pdsmc_td05_predictor_paper_observer
duration: 100.0
rates: {physics: 1000.0, publish: 200.0, control: 200.0}
fault_estimate: observer
observer: {gains: paper}
plant: {fault_case: 3, fault_case3_form: printed}
network: {delay: 0.5}
controller: {type: pdsmc, feedforward: corrected, delay_compensation: predictor}
