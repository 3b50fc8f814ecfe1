"""Layer 4: the constants of Sections 4-5 and the Appendix: t*/t_bar, H_m, the admissible dt/d_max,
zeta profiles, the design.
"""
