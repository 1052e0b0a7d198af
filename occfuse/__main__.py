"""``python -m occfuse``: the same as the ``occfuse`` command."""

from occfuse.cli.entry import main

main()
