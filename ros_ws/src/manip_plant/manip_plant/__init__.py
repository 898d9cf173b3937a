"""Plant side of the networked arm: fault and disturbance profiles, the simulator, the node."""
