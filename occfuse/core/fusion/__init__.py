"""Fusion of occupancy grids: the rules (eq. 18-21 and ours), the methods table, alignment."""
