"""The SITL's MAVLink and mocap endpoints."""
