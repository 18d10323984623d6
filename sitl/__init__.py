"""Software-in-the-loop helicopter: JSBSim 6-DOF, emulated ArduPilot heli autopilot, mocap emulator."""
