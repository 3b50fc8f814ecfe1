"""Layer 5: obligations with premises, the consistency check (z3), the falsifier, the workspace
check, verify.
"""
