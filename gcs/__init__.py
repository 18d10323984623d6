"""Ground-station autopilot: mocap poses in, SET_ATTITUDE_TARGET out."""
