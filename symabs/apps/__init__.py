"""Layer 7: uses of the abstractions: closed loop (Proposition 3.18), reach, the main job,
planning, studies, exports.
"""
