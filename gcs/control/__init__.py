"""Control and guidance: the cascade laws, guidance values to targets, the flare planner, the corridor."""
