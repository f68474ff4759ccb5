"""game_controller package."""
