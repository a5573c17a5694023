"""Solving the NLP: initial guesses, warm starts, the staged IPOPT solve and its interruption."""
