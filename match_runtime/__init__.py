"""match_runtime package."""
