"""Simulation and environment awareness (paper Sec. III-A, III-D): vehicle, sea, terrain, sensors."""
