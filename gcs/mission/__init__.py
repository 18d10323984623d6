"""Mission and sequencing: the mission and vehicle files, the phase machine."""
