"""Layer 9: the command line; it only calls the library."""
