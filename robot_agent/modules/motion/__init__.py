"""Motion-cycle modules (100 Hz)."""
