"""``import carmen``: a CARMEN text log (Radish, the Freiburg SLAM benchmarks) to ROS 2 MCAP.

The parsing is :mod:`occfuse.io.carmen`'s; this stage streams its records into a log writer.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from occfuse.errors import LogFormatError, OccfuseError, UsageError
from occfuse.io.atomic import check_outputs
from occfuse.io.carmen import READ_ERRORS, ImportReport, convert, open_text
from occfuse.io.carmen_survey import survey
from occfuse.io.log_writer import LogWriter


def import_carmen_to_files(
    src: str | os.PathLike[str],
    out: str | os.PathLike[str],
    overwrite: bool = False,
    max_range: float | None = None,
    progress: Callable[[int], None] | None = None,
) -> ImportReport:
    """Convert the CARMEN log ``src`` to the ROS 2 MCAP ``out``, in two streamed passes: the
    first finds each laser's no-return range (``max_range``, else PARAM, else detected, else
    80 m) and whether the poses are plain odometry, the second writes the log.

    Raises
    ------
    LogFormatError
        The file holds no CARMEN message (or cannot be decompressed); nothing is written.
    """
    check_outputs([out], overwrite, [src])
    path = Path(src)
    if not path.is_file():
        what = "not a file (a folder, device or FIFO)" if path.exists() else "no such file"
        raise UsageError(what, path, "check the path")
    report = ImportReport()
    try:
        with open_text(path) as f:  # first pass: the lasers' no-return ranges, the poses
            found = survey(f, path)
        for side in found.hist:
            report.no_return[side] = found.no_return(side, max_range)
        report.odometry_only = found.odometry_only
        limits = {side: nr.range_m for side, nr in report.no_return.items()}
        with open_text(path) as f, LogWriter(out, overwrite=overwrite) as writer:
            convert(f, writer, report, path, max_range, progress, limits)
            if not report.written:
                raise LogFormatError(
                    "not a CARMEN log: no FLASER, RLASER, ROBOTLASER1, ODOM "
                    "or TRUEPOS line could be read",
                    path,
                )
    except OccfuseError:  # (an output that cannot be written is also an OSError)
        raise
    except EOFError as err:  # a .gz / .bz2 cut short (a copy that did not finish)
        raise LogFormatError(
            f"the compressed file is cut short ({err})",
            path,
            "copy it again; or import what is readable: zcat FILE > part.log (gzip) or "
            "bzcat FILE > part.log (bzip2), then occfuse import carmen part.log",
        ) from err
    except READ_ERRORS as err:
        raise LogFormatError(f"cannot read: {err}", path) from err
    return report
