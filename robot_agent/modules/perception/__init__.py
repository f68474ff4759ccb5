"""Perception modules of the cognition cycle: the camera images to percepts."""
