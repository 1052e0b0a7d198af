"""Running jobs: in this process, in worker processes, or on a Dask cluster; each job's manifest."""

from __future__ import annotations

import contextlib
import itertools
import logging
import os
import signal
import time
import traceback
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from occfuse import __version__
from occfuse.errors import OccfuseError, Terminated, UsageError
from occfuse.io import jsonout
from occfuse.io.atomic import output_group, write_text_atomic
from occfuse.pipeline.jobs import Job, code_identity, input_hash, is_done

log = logging.getLogger(__name__)


@dataclass
class JobOutcome:
    """What happened to a job."""

    name: str
    status: str  # ok, skipped, failed
    seconds: float = 0.0
    error: str | None = None


JobRunner = Callable[[Job], dict[str, Any]]


def execute(job: Job, runner: JobRunner) -> JobOutcome:
    """Run one job in this process: its files (the runner writes them) and ``manifest.json``
    (which records the plan's outcome and the time per stage).

    Any error is caught and recorded (the manifest says ``failed``), so one bad job never stops
    the batch.
    """
    out = Path(job.out_dir)
    made = [p for p in (out, *out.parents) if not p.exists()]  # the folders this job creates
    out.mkdir(parents=True, exist_ok=True)
    try:
        return _execute_in(job, runner, out)
    except BaseException as err:
        if not isinstance(err, Exception):  # interrupted: no empty folder of a job never done
            for folder in made:
                with contextlib.suppress(OSError):  # (one that is not empty is kept)
                    folder.rmdir()
        raise


def _execute_in(job: Job, runner: JobRunner, out: Path) -> JobOutcome:
    """:func:`execute` in the job's folder ``out``."""
    t0 = time.perf_counter()
    manifest: dict[str, Any] = {
        "key": job.key,
        "occfuse_version": __version__,
        "code": code_identity(),
        "job": job.name,
        "method": job.method,
        "effective_config": job.params,
        "inputs": {
            k: {"path": v, "sha256": input_hash(Path(v)) if Path(v).exists() else None}
            for k, v in job.inputs.items()
        },
    }
    # Until its new manifest is written the job is not done: an interrupt or a kill midway
    # through a rerun must not leave new files under the old manifest's "ok".
    (out / "manifest.json").unlink(missing_ok=True)
    try:
        with output_group() as files:
            try:
                result = runner(job)
            except BaseException as err:
                if not isinstance(err, Exception):  # interrupted: the job's files as they were
                    files.rollback()
                raise
        manifest["status"] = "ok"
        manifest["seconds_per_stage"] = result.pop("_timings", {})
        manifest.update(result)
        error = None
    except Exception as err:  # noqa: BLE001 - a job's failure must not stop the batch
        manifest["status"] = "failed"
        error = str(err) if isinstance(err, OccfuseError) else f"{type(err).__name__}: {err}"
        manifest["error"] = error
        if not isinstance(err, OccfuseError):
            manifest["traceback"] = traceback.format_exc()
    manifest["seconds"] = round(time.perf_counter() - t0, 3)
    write_text_atomic(out / "manifest.json", jsonout.dumps(manifest, indent=2))
    return JobOutcome(job.name, manifest["status"], manifest["seconds"], error)


def _execute_default(job: Job) -> JobOutcome:
    from occfuse.pipeline.job import run_job

    return execute(job, run_job)


def run_jobs(
    jobs: Iterable[Job],
    workers: int = 1,
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    runner: Callable[[Job], JobOutcome] = _execute_default,
    force: bool = False,
) -> list[JobOutcome]:
    """Run the jobs not already done (every job with ``force``); return every job's outcome."""
    jobs = list(jobs)
    outcomes: dict[str, JobOutcome] = {}
    todo = []
    for job in jobs:
        if not force and is_done(job):
            outcomes[job.name] = JobOutcome(job.name, "skipped")
        else:
            todo.append(job)
    done = len(outcomes)
    if progress is not None:
        progress(done, len(jobs))
    for outcome in _dispatch(todo, workers, scheduler, runner):
        outcomes[outcome.name] = outcome
        done += 1
        if progress is not None:
            progress(done, len(jobs))
        if outcome.status == "failed":
            log.debug("job %s failed: %s", outcome.name, outcome.error)
    return [outcomes[j.name] for j in jobs]


def _dispatch(
    todo: list[Job], workers: int, scheduler: str | None, runner: Callable[[Job], JobOutcome]
) -> Iterable[JobOutcome]:
    if not todo:
        return
    if scheduler is not None:
        yield from _dispatch_dask(todo, scheduler, runner)
        return
    if workers <= 1 or len(todo) == 1:
        for job in todo:
            yield runner(job)
        return
    from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait

    # Only as many jobs in flight as workers: on an interrupt (Ctrl-C reaches the workers too)
    # the parent waits for the running jobs alone, not for a queue the pool has prefetched.
    queue = iter(todo)
    workers = min(workers, len(todo))
    import multiprocessing

    # set on an interrupt: a worker that takes a job afterwards (the pool hands a submitted job
    # to a worker before it runs, and an idle worker ignores the signal) drops it unstarted
    stop = multiprocessing.Event()
    with ProcessPoolExecutor(
        max_workers=workers, initializer=_idle_worker, initargs=(stop,)
    ) as pool:

        def submit(job: Job) -> Future[JobOutcome]:
            # workers are forked by a submit: with SIGINT and SIGTERM blocked, so that neither
            # can kill one before it ignores them (a worker killed while it waits for a job
            # holds the pool's queue lock, and the other workers and the shutdown wait for it
            # for ever); a signal sent meanwhile reaches this process when they are unblocked
            with _signals_blocked():
                return pool.submit(_interruptible, runner, job)

        running = {submit(job) for job in itertools.islice(queue, workers)}
        try:
            while running:
                done, running = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    running.update(submit(job) for job in itertools.islice(queue, 1))
                    yield fut.result()
        except BaseException as err:
            stop.set()
            if isinstance(err, Terminated):  # SIGTERM reached this process alone: stop the
                _interrupt_workers(pool)  # running jobs as Ctrl-C would (they roll back)
            pool.shutdown(wait=True, cancel_futures=True)
            raise


def _interrupt_workers(pool: Any) -> None:
    """Send SIGINT to the pool's worker processes (a job running there stops and cleans up)."""
    for proc in list(getattr(pool, "_processes", {}).values()):
        with contextlib.suppress(OSError, AttributeError):
            os.kill(proc.pid, signal.SIGINT)


_SIGNALS = {signal.SIGINT, signal.SIGTERM}


@contextlib.contextmanager
def _signals_blocked() -> Iterator[None]:
    """SIGINT and SIGTERM held back from this thread (and processes it forks) inside."""
    if not hasattr(signal, "pthread_sigmask"):  # (Windows: no signal masks, no fork)
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


_STOP: Any = None  # in a pool worker: the parent's stop event (see _dispatch)
_SIGNALLED = False  # in a pool worker: Ctrl-C or SIGTERM arrived while it was idle
_DECIDE_S = 2.0  # how long a signalled worker waits for the parent's stop before its job


def _note_signal(signum: int, frame: Any) -> None:
    global _SIGNALLED
    _SIGNALLED = True


def _idle_worker(stop: Any = None) -> None:
    """Pool workers only note Ctrl-C and SIGTERM while idle; the parent stops them.

    Killed while waiting for a job, a worker would leave the pool's queue lock held (the other
    workers and the parent's shutdown then wait for ever), and a handler that raised would
    print a traceback. The parent, which gets the same signals, interrupts the running jobs,
    sets ``stop`` and shuts the pool down. The signals were blocked across the fork (``submit``
    in :func:`_dispatch`) and are unblocked here, once handled.
    """
    global _STOP, _SIGNALLED
    _STOP, _SIGNALLED = stop, False
    signal.signal(signal.SIGINT, _note_signal)
    signal.signal(signal.SIGTERM, _note_signal)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)


def _raise_terminated(signum: int, frame: Any) -> None:
    raise Terminated()


def _interruptible(runner: Callable[[Job], JobOutcome], job: Job) -> JobOutcome:
    """Run one job in a pool worker with Ctrl-C and SIGTERM enabled: they stop the job (its
    files rolled back), not the worker.

    A job handed over after an interrupt is dropped unstarted: the parent's ``stop`` is set,
    or the worker was signalled while idle (Ctrl-C reaches the whole process group) and the
    parent sets ``stop`` within :data:`_DECIDE_S` (a signal to this worker alone does not stop
    the batch: the job then runs). The checks come after the handlers are installed, so that
    no signal falls between them.
    """
    global _SIGNALLED
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        if _STOP is not None:
            signalled, _SIGNALLED = _SIGNALLED, False
            if _STOP.is_set() or (signalled and _STOP.wait(_DECIDE_S)):
                raise KeyboardInterrupt
        return runner(job)
    finally:
        signal.signal(signal.SIGINT, _note_signal)
        signal.signal(signal.SIGTERM, _note_signal)


def _dispatch_dask(
    todo: list[Job], address: str, runner: Callable[[Job], JobOutcome]
) -> Iterable[JobOutcome]:
    try:
        from distributed import Client, as_completed
    except ImportError as err:
        raise UsageError(
            "--scheduler needs Dask distributed", hint="pip install 'occfuse[dask]'"
        ) from err
    try:
        client = Client(address, timeout=10)
    except (OSError, TimeoutError) as err:
        raise UsageError(
            f"cannot reach the Dask scheduler at {address}: {err}",
            hint="start one with `dask scheduler` and workers with `dask worker`",
        ) from err
    try:
        futures = client.map(runner, todo, pure=False)
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.close()
