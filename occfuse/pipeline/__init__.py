"""``occfuse run``: a YAML pipeline of stages over a matrix of situations and methods.

A pipeline file declares its inputs (logs, pattern grids, calibration), the stages with their
parameters (build-grid, fuse, plan, evaluate; calibrate when the camera is calibrated from
logs), and a matrix of situations x methods. Each (situation, method) pair is a *job*: it builds
the method's grid from the situation's log, plans a path on it and evaluates path and grid
against the situation's pattern grid, writing its outputs and a ``manifest.json`` (effective
config, input hashes, occfuse version, time per stage) under ``OUT/jobs/<situation>/<method>/``.

A job whose inputs, parameters and code (:func:`code_identity`) are unchanged (same content
hash) is skipped, so an interrupted batch resumes where it stopped and changing one parameter
re-runs only the jobs it touches. Jobs run in this process, in ``-j N`` worker processes, or on
a Dask cluster. A failing job is reported and does not stop the others. The report
(``table.md``, ``table.csv`` and figures) is written from every job's ``metrics.json`` and
``manifest.json``.
"""
