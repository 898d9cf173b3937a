name: case3_pdsmc_predictor
duration: 100.0
plant: {fault_case: 3}
network: {delay: 0.5}
controller: {type: pdsmc, delay_compensation: predictor}
fault_estimate: oracle
