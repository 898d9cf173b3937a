"""Fault-tolerant control of the networked arm: the laws of section 4, delay compensation, node."""
