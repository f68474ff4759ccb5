"""The simulated hardware layer: the only code of the robot that sees the scene snapshot."""
