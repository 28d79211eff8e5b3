"""The two tasks as pure functions: 3D data collection and 3D target tracking."""
