# The whole scheme on the continuous reading of case 3 (the triangle, DESIGN.md section 3):
# PDSMC compensating with the observer's estimate, td = 0.5 s, predictor. Without the printed
# profile's 18 N m jumps (unknowable for td), the delayed-frame loop stays bounded.
name: pdsmc_td05_predictor_observer_triangle
duration: 100.0
rates: {physics: 1000.0, publish: 200.0, control: 200.0}
fault_estimate: observer
observer: {design: certified, jump_detection: true}
plant: {fault_case: 3, fault_case3_form: triangle}
network: {delay: 0.5}
controller: {type: pdsmc, feedforward: corrected, delay_compensation: predictor}
