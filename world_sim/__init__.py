"""world_sim package."""
