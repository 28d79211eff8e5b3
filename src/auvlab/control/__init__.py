"""Low-level controllers (paper Sec. III-B): S-surface, PID, PVS autopilot and Ideal mode."""
