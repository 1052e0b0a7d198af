"""Everything that touches files: logs, grids, paths and results."""
