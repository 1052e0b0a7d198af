"""Pure math: grids, sensor models, fusion, planning, evaluation.

Nothing in this package opens a file, parses YAML, prints or imports click/mcap; a test checks
its imports.
"""
