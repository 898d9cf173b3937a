# Fault case 1 estimated by the observer in the delayed frame (Figure 1); PDSMC with the predictor at td = 0.5 s. The controller compensates with the true fault (oracle); the observer runs beside it.
name: estimation_case1
duration: 100.0
rates: {physics: 1000.0, publish: 200.0, control: 200.0}
fault_estimate: oracle
observer: {gains: paper}
plant: {fault_case: 1}
network: {delay: 0.5}
controller: {type: pdsmc, delay_compensation: predictor}
