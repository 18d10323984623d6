"""The application: command line, the ground station's loop and its configuration."""
