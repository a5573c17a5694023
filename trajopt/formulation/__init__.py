"""The optimisation problem: settings, board design, dynamics, contact laws,
the impact map and their transcription into one NLP (the lowest layer)."""
