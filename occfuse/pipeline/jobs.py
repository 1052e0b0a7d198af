"""Jobs of a pipeline: one per (situation, method), each with the content hash that decides
whether it must run again."""

from __future__ import annotations

import functools
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from occfuse import __version__
from occfuse.config import to_dict
from occfuse.io.atomic import check_contained
from occfuse.io.hashing import file_sha256
from occfuse.pipeline.config import Pipeline, folder_name

_HASHES: dict[tuple[str, int, int], str] = {}


@functools.cache
def code_identity() -> str:
    """occfuse's version and a hash of its own source files, for job keys and manifests.

    A job (or cached grid, or calibration) made by other code, an upgrade or a local edit, runs
    again rather than being reused: numbers in a table all come from the code that printed it.
    """
    root = Path(__file__).resolve().parents[1]  # the occfuse package
    digest = hashlib.sha256()
    for source in sorted(root.rglob("*.py")):
        digest.update(source.relative_to(root).as_posix().encode() + b"\0")
        digest.update(source.read_bytes())
    return f"{__version__}+{digest.hexdigest()[:12]}"


def input_hash(path: Path) -> str:
    """SHA-256 of a file or folder, cached by path, size and modification time."""
    st = path.stat()
    key = (str(path.resolve()), st.st_size, int(st.st_mtime_ns))
    if key not in _HASHES:
        _HASHES[key] = file_sha256(path)
    return _HASHES[key]


@dataclass
class Job:
    """One (situation, method) pair, with everything a worker needs (plain data, picklable)."""

    situation: str
    method: dict[str, Any]
    params: dict[str, Any]
    inputs: dict[str, str]
    out_dir: str
    key: str = ""

    @property
    def name(self) -> str:
        """``situation/method``."""
        return f"{self.situation}/{self.method['label']}"


def make_jobs(
    pipe: Pipeline, base: Path, out: Path, calibration: dict[str, str] | None = None
) -> list[Job]:
    """Expand the matrix into jobs, each with its content hash."""
    jobs = []
    stages = to_dict(pipe.stages)
    for sname in pipe.matrix.situations:
        sit = pipe.inputs.situations[sname]
        files = {"log": str((base / sit.log).resolve())}
        if sit.pattern is not None:
            files["pattern"] = str((base / sit.pattern).resolve())
        files.update(calibration or {})
        for m in pipe.matrix.methods:
            params = {
                "stages": stages,
                "start": sit.start,
                "goal": sit.goal,
                "situation_label": sit.label or sname,
            }
            folder = out / "jobs" / folder_name(sname, "situation") / folder_name(m.label, "label")
            check_contained(folder, out / "jobs")
            job = Job(sname, to_dict(m), params, files, str(folder))
            job.key = job_key(job)
            jobs.append(job)
    return jobs


def job_key(job: Job) -> str:
    """The content hash that decides whether a job must run again."""
    content = {
        "version": code_identity(),
        "situation": job.situation,
        "method": job.method,
        "params": job.params,
        "inputs": {
            k: input_hash(Path(v)) if Path(v).exists() else v for k, v in sorted(job.inputs.items())
        },
    }
    text = json.dumps(content, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def is_done(job: Job) -> bool:
    """Whether the job's manifest says it ran to completion with this very key."""
    manifest = Path(job.out_dir) / "manifest.json"
    try:
        data = json.loads(manifest.read_text())
    except (OSError, ValueError):
        return False
    return bool(
        data.get("key") == job.key
        and data.get("status") == "ok"
        and (Path(job.out_dir) / "grid.npz").exists()
    )
