"""Estimation: poses in, the vehicle and pad state out."""
