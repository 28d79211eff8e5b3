"""Simulation and environment awareness (paper Sec. III-A, III-D).

Vehicle dynamics, sea, terrain and sensors.
"""
