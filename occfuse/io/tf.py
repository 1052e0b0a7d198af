"""Transforms read from a log's TF topics (``/tf_static``, and ``/tf`` for static ones)."""

from __future__ import annotations

from occfuse.core.frames import static_transforms
from occfuse.io.logs import LogReader
from occfuse.types import Transform


def read_static_transforms(reader: LogReader) -> dict[str, Transform]:
    """Every static transform of the log by child frame (the last one sent wins)."""
    tf_topics = [t for t, info in reader.topics().items() if info.kind == "tf"]
    return static_transforms(transforms for _, transforms in reader.read(tf_topics))
