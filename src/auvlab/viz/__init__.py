"""Plots, 3D views and animations."""
