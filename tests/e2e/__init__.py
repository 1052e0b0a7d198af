"""The ``occfuse`` command line as a user runs it: commands, pipelines, interrupts."""
