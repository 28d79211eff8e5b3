"""The paper's experiments: Table II, Figs. 3-6 and the one-command reproduction."""
