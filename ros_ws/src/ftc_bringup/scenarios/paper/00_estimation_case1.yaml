# Fault case 1 estimated by the observer in the delayed frame (Figure 1); PDSMC with the predictor at td = 0.5 s. The controller compensates with the observer's own estimate (certified design, jump detection): the closed loop of diagnosis and control.
name: estimation_case1
duration: 100.0
rates: {physics: 1000.0, publish: 200.0, control: 200.0}
fault_estimate: observer
observer: {design: certified, jump_detection: true}
plant: {fault_case: 1}
network: {delay: 0.5}
controller: {type: pdsmc, delay_compensation: predictor}
