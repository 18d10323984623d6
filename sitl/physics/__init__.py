"""Physics: airframe constants, rotor, JSBSim, pad contact, the world step."""
