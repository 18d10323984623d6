"""Sensor emulation: the motion-capture system."""
