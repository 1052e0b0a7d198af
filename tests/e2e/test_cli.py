"""The command line: info on the sample log, the error boundary and exit codes."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from click.testing import CliRunner

from occfuse.cli.main import cli
from occfuse.errors import EXIT_DATA, EXIT_USAGE

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
DEMO = SAMPLES / "normal.mcap"


def run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(cli, list(args))
    return result.exit_code, result.stdout, result.stderr


def test_info_json_on_sample_log() -> None:
    import math

    import yaml

    truth = yaml.safe_load((SAMPLES / "normal.truth.yaml").read_text())
    duration = truth["duration_s"]
    code, out, _ = run("info", str(DEMO), "--json")
    assert code == 0
    info = json.loads(out)
    topics = {t["topic"]: t for t in info["topics"]}
    # the world's rates: poses 20 Hz from t = 0; laser 10 Hz, sonar rings 5 Hz x 16, camera 5 Hz
    assert topics["/pose"]["count"] == math.floor(duration * 20 + 1e-9) + 1
    assert topics["/scan"]["count"] == math.floor((duration - 0.05) * 10 + 1e-9) + 1
    assert topics["/sonar"]["count"] == 16 * (math.floor((duration - 0.05) * 5 + 1e-9) + 1)
    assert topics["/scan"]["rate_hz"] == pytest.approx(10.0, rel=1e-6)
    assert topics["/scan"]["type"] == "sensor_msgs/msg/LaserScan"
    assert topics["/scan"]["kind"] == "laser"
    assert topics["/camera/image/compressed"]["kind"] == "image"
    assert topics["/sonar"]["frames"] == [f"sonar_{k}" for k in range(16)]
    assert info["duration_s"] == pytest.approx(duration, abs=0.06)
    assert info["message_count"] == sum(t["count"] for t in info["topics"])
    static = {(s["parent"], s["child"]): s for s in info["static_transforms"]}
    assert static[("base_link", "laser")]["translation"] == pytest.approx([0.1, 0.0, 0.3])
    assert static[("base_link", "sonar_4")]["yaw_deg"] == pytest.approx(90.0)
    assert info["profile"] == "ros2"


def test_info_table_names_topics() -> None:
    code, out, _ = run("info", str(DEMO))
    assert code == 0
    for topic in ("/scan", "/sonar", "/pose", "/camera/image/compressed", "/tf_static"):
        assert topic in out
    assert "static transforms" in out


def test_missing_log_is_a_one_line_usage_error(tmp_path: Path) -> None:
    missing = tmp_path / "nope.mcap"
    code, _, err = run("info", str(missing))
    assert code == EXIT_USAGE
    assert err.strip().count("\n") == 0
    assert err.startswith("error: ") and str(missing) in err


def test_not_an_mcap_is_a_data_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_text("hello, I am not a log\n")
    code, _, err = run("info", str(bad))
    assert code == EXIT_DATA
    assert err.strip().count("\n") == 0
    assert "not an MCAP file" in err and str(bad) in err
    assert "Traceback" not in err


def test_truncated_log_says_salvage(tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    data = DEMO.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    code, _, err = run("info", str(cut))
    assert code == EXIT_DATA
    assert "--salvage" in err and "byte" in err
    code, out, _ = run("info", str(cut), "--salvage", "--json")
    assert code == 0
    info = json.loads(out)
    full = json.loads(run("info", str(DEMO), "--json")[1])["message_count"]
    assert 0 < info["message_count"] < full
    assert "recovered" in info["salvage"]


def test_version_and_help() -> None:
    code, out, _ = run("--version")
    assert code == 0 and "occfuse" in out
    code, out, _ = run("info", "--help")
    assert code == 0 and "Examples" in out


def test_unknown_option_is_usage_error() -> None:
    code, _, _ = run("info", str(DEMO), "--no-such-option")
    assert code == EXIT_USAGE


def test_internal_error_is_one_line_without_traceback(monkeypatch: pytest.MonkeyPatch) -> None:
    import occfuse.stages.info as info_mod  # (imported by the info command when it runs)

    def boom(*a: object, **k: object) -> None:
        raise RuntimeError("kaboom")

    monkeypatch.setattr(info_mod, "log_info", boom)
    code, _, err = run("info", str(DEMO))
    assert code == EXIT_DATA
    assert "internal error" in err and "kaboom" in err and "Traceback" not in err
    code, _, err = run("-v", "info", str(DEMO))
    assert "Traceback" in err


def test_interrupt_exits_130(monkeypatch: pytest.MonkeyPatch) -> None:
    import occfuse.stages.info as info_mod  # (imported by the info command when it runs)

    def interrupted(*a: object, **k: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(info_mod, "log_info", interrupted)
    code, _, err = run("info", str(DEMO))
    assert code == 130
    assert "interrupted" in err


@pytest.mark.parametrize(
    "args",
    [
        ["plan", "g.npz", "--start", "nan,5", "--goal", "1,1", "-o", "p.json"],
        ["plan", "g.npz", "--start", "1,1", "--goal", "inf,1", "-o", "p.json"],
        [
            "plan",
            "g.npz",
            "--start",
            "1,1",
            "--goal",
            "2,2",
            "--robot-radius",
            "nan",
            "-o",
            "p.json",
        ],
        ["evaluate", "p.json", "--pattern", "g.npz", "--cell-size", "nan"],
        ["evaluate", "p.json", "--pattern", "g.npz", "--robot-radius", "inf"],
        ["build-grid", "log.mcap", "--sensor", "laser", "--resolution", "nan", "-o", "g.npz"],
        ["fuse", "a.npz", "b.npz", "--method", "two-grid", "--threshold", "nan", "-o", "f.npz"],
        ["import", "carmen", "x.clf", "--max-range", "inf", "-o", "x.mcap"],
    ],
)
def test_non_finite_numbers_are_usage_errors(tmp_path: Path, args: list[str]) -> None:
    """NaN and inf pass click's range checks; every numeric option refuses them (exit 2)."""
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 2, result.output
    assert "finite" in result.stderr and "Traceback" not in result.output


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_device_or_fifo_given_as_a_log_says_so(tmp_path: Path) -> None:
    fifo = tmp_path / "fifo.mcap"
    os.mkfifo(fifo)
    for path in (os.devnull, str(fifo)):
        code, _, err = run("info", path)
        assert code == EXIT_DATA and err.splitlines() == [
            f"error: {path}: not a log: neither a file nor a folder (a device or FIFO?) "
            "(give an .mcap, .bag or .db3 file or a rosbag2 folder)"
        ]
        code, _, err = run("import", "carmen", path, "-o", str(tmp_path / "c.mcap"))
        assert code == EXIT_USAGE and "not a file (a folder, device or FIFO)" in err
