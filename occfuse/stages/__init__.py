"""The application layer: what each command does, one module per command.

Each module has an in-memory function returning a typed result (grid, health, provenance, path,
metrics) and a thin ``..._to_files`` wrapper that checks every output before any work and writes
them atomically. The CLI and ``occfuse run`` (:mod:`occfuse.pipeline`) call these same functions.
"""
