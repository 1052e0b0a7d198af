"""Running a pipeline file end to end: calibration, jobs, report (``occfuse run``)."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from occfuse.io.atomic import write_text_atomic
from occfuse.pipeline.config import Pipeline, load_pipeline
from occfuse.pipeline.execute import JobOutcome, run_jobs
from occfuse.pipeline.jobs import code_identity, input_hash, make_jobs
from occfuse.pipeline.report import write_report


@dataclass
class RunSummary:
    """What a run did."""

    out: Path
    ran: int = 0
    skipped: int = 0
    failures: list[JobOutcome] = field(default_factory=list)
    table: str = ""


def output_dir(pipe: Pipeline, base: Path, output: str | os.PathLike[str] | None) -> Path:
    """``-o``, else the pipeline's ``output`` (relative to its file), else ``out/NAME``."""
    if output is not None:
        return Path(output)
    if pipe.output is not None:
        return (base / pipe.output).resolve()
    return Path("out") / pipe.name


def calibrate(pipe: Pipeline, base: Path, out: Path) -> dict[str, str]:
    """The camera files the jobs use: given ones, or calibrated from the given logs.

    Calibration runs again only when its inputs changed (a manifest keeps their hash).
    """
    c = pipe.inputs.calibration
    files: dict[str, str] = {}
    if c.camera is not None:
        files["camera"] = str((base / c.camera).resolve())
    if c.profile != "gaussian":
        files["profile"] = str((base / c.profile).resolve())
    steps = {
        k: v
        for k, v in (
            ("distortion", c.distortion_pattern),
            ("ground", c.ground_log),
            ("profile", c.profile_log),
        )
        if v is not None
    }
    if not steps:
        return files
    from occfuse.stages import calibrate as camera_stage

    folder = out / "calibration"
    folder.mkdir(parents=True, exist_ok=True)
    camera, profile = folder / "camera.yaml", folder / "profile.npz"
    key_src = {k: input_hash(base / v) for k, v in steps.items()}
    key_src.update({k: input_hash(Path(v)) for k, v in files.items()})
    key = hashlib.sha256(
        json.dumps({"v": code_identity(), **key_src}, sort_keys=True).encode()
    ).hexdigest()
    manifest = folder / "manifest.json"
    done = manifest.exists() and json.loads(manifest.read_text()).get("key") == key
    if not done:
        if "distortion" in steps:
            camera_stage.calibrate_distortion(
                base / steps["distortion"], camera, True, files.get("camera")
            )
        elif "camera" in files:
            camera.write_bytes(Path(files["camera"]).read_bytes())
        if "ground" in steps:
            camera_stage.calibrate_ground(base / steps["ground"], camera, camera, True)
        if "profile" in steps:
            camera_stage.calibrate_profile(base / steps["profile"], camera, "laser", profile, True)
        write_text_atomic(manifest, json.dumps({"key": key, "inputs": key_src}, indent=2))
    files["camera"] = str(camera)
    if "profile" in steps:
        files["profile"] = str(profile)
    return files


def run_pipeline(
    path: str | os.PathLike[str],
    output: str | os.PathLike[str] | None = None,
    workers: int = 1,
    scheduler: str | None = None,
    force: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> RunSummary:
    """Run a pipeline file: every job not already done (all with ``force``), then the report.

    ``progress`` is called with (jobs finished, jobs in all).
    """
    pipe, base = load_pipeline(path)
    out = output_dir(pipe, base, output)
    out.mkdir(parents=True, exist_ok=True)
    cal = calibrate(pipe, base, out)
    jobs = make_jobs(pipe, base, out, cal)
    outcomes = run_jobs(jobs, workers, scheduler, progress, force=force)
    summary = RunSummary(out)
    for o in outcomes:
        if o.status == "skipped":
            summary.skipped += 1
        elif o.status == "failed":
            summary.ran += 1
            summary.failures.append(o)
        else:
            summary.ran += 1
    write_report(pipe, jobs, out)
    summary.table = (out / "table.md").read_text()
    return summary
