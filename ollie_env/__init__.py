"""ollie_env: the skater model, reference motions, simulator and Gymnasium env."""

__version__ = "0.1.0"
