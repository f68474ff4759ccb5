"""Modules of the robot stack, one per file, named after what they provide."""
