"""Layer 2: rigorous numerics: interval arithmetic with outward rounding, enclosures, the sign
prover, the bounds calculus, the validated integrator.
"""
