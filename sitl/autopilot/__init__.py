"""Emulation of the onboard autopilot (ArduPilot traditional helicopter)."""
