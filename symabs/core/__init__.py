"""Layer 0: errors, verdicts (three-valued), exact numbers, scheduling."""
