"""Cognition-cycle modules (every third motion tick)."""
