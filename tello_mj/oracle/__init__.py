"""Optimal paths: the lattice breadth-first search that labels data (planner, labeller) and the
exact reference it is measured against (exact)."""
