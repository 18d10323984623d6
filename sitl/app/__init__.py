"""The SITL application: command line, world file, scheduling loop and lockstep."""
