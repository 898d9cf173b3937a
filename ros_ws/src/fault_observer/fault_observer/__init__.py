"""Fault diagnosis: LMI gain design (eq. 9), the adaptive observer (eqs. 5, 10), the node."""
