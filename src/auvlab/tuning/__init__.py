"""LLM-enhanced joint optimisation of reward weights and controller gains (paper Sec. III-C)."""
