"""teamcomm package."""
