# Fault case 3 (printed), pd_comp (corrected feed-forward), td = 0.0 s, delay compensation none. The controller compensates with the observer's own estimate (certified design, jump detection): the closed loop of diagnosis and control.
name: pdcomp_corrected_td0
duration: 100.0
rates: {physics: 1000.0, publish: 200.0, control: 200.0}
fault_estimate: observer
observer: {design: certified, jump_detection: true}
plant: {fault_case: 3, fault_case3_form: printed}
network: {delay: 0.0}
controller: {type: pd_comp, feedforward: corrected, delay_compensation: none}
