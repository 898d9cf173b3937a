"""ROS-free analysis of the FTC experiments: scenarios, reference simulation, metrics."""
