"""Optimal paths: the problem (planner), the search that labels data (labeller) and the room maps
that guide it and prove rooms unreachable (costmap), and the exact reference it is measured against
(exact)."""
