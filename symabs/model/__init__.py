"""Layer 3: the objects of Sections 2-3: neighbour sets, agent classes, dynamics, cells, reference
trajectories, symmetry.
"""
