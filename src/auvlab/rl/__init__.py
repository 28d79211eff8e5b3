"""TD3 training and evaluation over the low-level controllers."""
