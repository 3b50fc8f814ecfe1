"""Compiled (numba) kernels of the rigorous numerics: RK4 tapes, orbits, cell counts."""
