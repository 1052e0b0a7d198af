"""The ``occfuse`` command line: one module per command over importable functions."""
