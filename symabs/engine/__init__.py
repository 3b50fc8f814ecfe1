"""Layer 6: the abstraction engine: pattern tables, transition systems (Definition 3.15), stores."""
