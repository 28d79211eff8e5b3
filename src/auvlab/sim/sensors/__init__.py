"""Environment-aware sensors: H-ADCP, sonar, USBL from a USV, depth sensor and IMU."""
