"""The shipped sample log is what its generator writes.

Bytes are not compared: the MCAP header names the writing occfuse version, and zstd's output
may change between zstandard releases. Every message (topic, type, log time and CDR bytes) is.
"""

from __future__ import annotations

from pathlib import Path

from occfuse.io.logs import LogReader
from occfuse.sim.demo import write_demo_log

ROOT = Path(__file__).resolve().parents[1]


def _messages(path: Path) -> list[tuple[str, str, int, bytes]]:
    return [(m.topic, m.msgtype, m.log_time, m.data) for m in LogReader(path).raw_messages()]


def test_demo_log_regenerates_identically(tmp_path: Path) -> None:
    out = tmp_path / "demo.mcap"
    write_demo_log(out)
    fresh, shipped = _messages(out), _messages(ROOT / "sample_logs" / "demo.mcap")
    assert len(fresh) == len(shipped) == 2681
    assert fresh == shipped
