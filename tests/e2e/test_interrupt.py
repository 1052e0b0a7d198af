"""Interrupting a command (SIGINT, Ctrl-C) leaves no partial output and exits 130.

Real long commands run in a subprocess of their own session and get SIGINT once they are busy,
as a terminal's Ctrl-C would send it (to the whole process group) or as ``kill -INT`` does (to
the parent alone). Then the exit code is 130, stderr is the one line ``error: interrupted ...``
without a traceback, and the output folder holds no output of the interrupted command and no
temporary file. The in-process tests interrupt (or fail) a command deterministically between
two of its outputs: those written before are removed, and the files they replaced restored.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import weakref
from collections.abc import Callable
from pathlib import Path

import click
import numpy as np
import pytest
from click.testing import CliRunner

from occfuse.cli.main import cli
from occfuse.errors import EXIT_DATA, EXIT_INTERRUPTED, EXIT_TERMINATED, GridError, Terminated
from occfuse.io.grids import load_grid

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_logs"
INTEL = SAMPLES / "real" / "intel-corrected.mcap"

posix_only = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals and sessions")
needs_proc = pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="needs /proc")


def _default_sigint() -> None:
    """In the child before exec: SIGINT back to its default, so Python installs its handler.

    A test run started in the background (``pytest &`` in a script) has SIGINT ignored, and an
    ignored signal stays ignored across exec: the command would never see the interrupt.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(cwd: Path, *args: str | Path) -> subprocess.Popen[str]:
    """``python -m occfuse.cli.main ARGS`` in ``cwd``, in a session (process group) of its own."""
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
    }
    return subprocess.Popen(
        [sys.executable, "-m", "occfuse.cli.main", *map(str, args)],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=_default_sigint,
    )


def wait_until(proc: subprocess.Popen[str], busy: Callable[[], bool], timeout: float = 60) -> None:
    """Poll until ``busy()`` says the command is working; fail if it ends or takes too long."""
    t0 = time.monotonic()
    while not busy():
        assert proc.poll() is None, f"ended before it was interrupted: {proc.communicate()}"
        assert time.monotonic() - t0 < timeout, "never started working"
        time.sleep(0.02)


def interrupt(
    proc: subprocess.Popen[str],
    group: bool = True,
    timeout: float = 60,
    sig: signal.Signals = signal.SIGINT,
) -> tuple[int, str]:
    """Send ``sig`` (to the process group, as Ctrl-C, ``timeout`` or Slurm do, or to the process
    alone); wait."""
    assert proc.poll() is None, "the command ended before it was interrupted"
    if group:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"still running {timeout} s after {sig.name}")
    return proc.returncode, err


def assert_interrupted(code: int, err: str) -> None:
    lines = err.strip().splitlines()
    assert code == EXIT_INTERRUPTED, err
    assert "Traceback" not in err, err
    assert len(lines) == 1 and lines[0].startswith("error: interrupted"), err


def temporaries(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if ".tmp" in p.name]


def opened(pid: int, path: Path) -> Callable[[], bool]:
    """Whether process ``pid`` has ``path`` open (it is reading the log)."""
    target = str(path.resolve())

    def check() -> bool:
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
            return any(os.readlink(f"/proc/{pid}/fd/{fd}") == target for fd in fds)
        except OSError:  # the process or one of its descriptors went away meanwhile
            return False

    return check


# ---------------------------------------------------------------------------------------------
# Real commands, interrupted while they work.


@posix_only
@needs_proc
@pytest.mark.slow
def test_build_grid_interrupted_leaves_nothing(tmp_path: Path) -> None:
    # about 2.5 s of reading, mapping at 1 cm and writing after the log is opened
    proc = start(
        tmp_path,
        "build-grid",
        INTEL,
        "--sensor",
        "laser",
        "--resolution",
        "0.01",
        "-o",
        "OUT.npz",
        "--png",
        "OUT.png",
        "--map-yaml",
        "MAP.yaml",
    )
    wait_until(proc, opened(proc.pid, INTEL))
    time.sleep(0.3)
    assert_interrupted(*interrupt(proc))
    assert list(tmp_path.iterdir()) == []


@posix_only
@pytest.mark.slow
def test_simulate_interrupted_leaves_nothing(tmp_path: Path) -> None:
    world = tmp_path / "long.yaml"  # the normal drive four times over: about 7 s to simulate
    loop = "[4.8, 5.4], [5.2, 7.0], [3.0, 7.6], [1.6, 7.4], [1.5, 5.6], [3.0, 6.4]"
    world.write_text(
        f"extends: {ROOT / 'configs' / 'worlds' / 'normal.yaml'}\nrobot:\n"
        f"  start: [1.5, 5.4, 0.0]\n  waypoints: [{', '.join([loop] * 4)}]\n"
    )
    proc = start(tmp_path, "simulate", world, "-o", "sim.mcap", "--preview", "sim.png")
    wait_until(proc, lambda: bool(temporaries(tmp_path)))  # the log is being written
    time.sleep(1.0)
    assert_interrupted(*interrupt(proc))
    assert [p.name for p in tmp_path.iterdir()] == ["long.yaml"]


PIPELINE = """\
name: interrupted
inputs:
  situations:
    normal: {log: %(s)s/normal.mcap, pattern: %(s)s/normal.pattern.npz,
             start: [1.2, 5.2], goal: [5.2, 7.6]}
    doorway: {log: %(s)s/doorway.mcap, pattern: %(s)s/doorway.pattern.npz,
              start: [3.0, 3.0], goal: [3.0, 7.2]}
stages:
  build-grid: {resolution: 0.05}
matrix:
  situations: [normal, doorway]
  methods:
    - {label: sonar, sensors: [sonar]}
    - {label: laser, sensors: [laser]}
    - {label: two, sensors: [sonar, laser], method: two-grid}
    - {label: filtered, sensors: [sonar, laser], method: one-grid-filtered}
"""


@posix_only
@pytest.mark.parametrize("group", [True, False], ids=["ctrl-c", "kill-parent"])
@pytest.mark.slow
def test_run_with_two_workers_interrupted(tmp_path: Path, group: bool) -> None:
    """Eight jobs of about 2 s on two workers; SIGINT a second after the first job started.

    With Ctrl-C the workers are interrupted too; with ``kill -INT`` of the parent they finish
    their job. Either way the jobs not started are dropped (so fewer than eight ran: before the
    fix the pool ran every queued job first), no worker is left, and what the jobs wrote is
    whole: every file loads, no temporary is left.
    """
    pipeline = tmp_path / "pipe.yaml"
    pipeline.write_text(PIPELINE % {"s": SAMPLES})
    out = tmp_path / "out"
    proc = start(tmp_path, "run", pipeline, "-j", "2", "-o", out)
    wait_until(proc, (out / "jobs").is_dir)
    time.sleep(1.0)
    assert_interrupted(*interrupt(proc, group))
    with pytest.raises(ProcessLookupError):  # no worker left in the command's process group
        for _ in range(50):
            os.killpg(proc.pid, 0)
            time.sleep(0.1)
    assert temporaries(tmp_path) == []
    manifests = list(out.glob("jobs/*/*/manifest.json"))
    assert len(manifests) < 8
    assert [d for d in out.glob("jobs/*/*") if not any(d.iterdir())] == []  # no empty job
    for path in out.rglob("*"):
        if path.suffix == ".npz":
            load_grid(path)
        elif path.suffix == ".json":
            json.loads(path.read_text())
    for manifest in manifests:
        if json.loads(manifest.read_text())["status"] == "ok":
            assert (manifest.parent / "metrics.json").is_file()
    assert not (out / "table.md").exists()  # the report is written after the last job only


@posix_only
@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_run_interrupted_while_a_worker_is_idle(tmp_path: Path, sig: signal.Signals) -> None:
    """Three jobs on two workers: Ctrl-C, or SIGTERM to the process group (as ``timeout`` and
    Slurm send it), once the second has finished and the third runs.

    The idle worker must not print multiprocessing's traceback; stderr stays one line. (Killed
    by SIGTERM while it waited for a job, it held the pool's queue lock: the command hung.)
    """
    pipeline = tmp_path / "pipe.yaml"
    methods = PIPELINE.split("  methods:\n")[1].splitlines()
    one = PIPELINE.replace("[normal, doorway]", "[normal]").split("  methods:\n")[0]
    pipeline.write_text(
        one % {"s": SAMPLES}
        + "  methods:\n"
        + "\n".join([methods[1], methods[0], methods[3]])
        + "\n"
    )  # laser (short), sonar, filtered (long)
    out = tmp_path / "out"
    proc = start(tmp_path, "run", pipeline, "-j", "2", "-o", out)
    jobs = out / "jobs" / "normal"
    wait_until(
        proc, lambda: {p.parent.name for p in jobs.glob("*/manifest.json")} >= {"laser", "sonar"}
    )
    code, err = interrupt(proc, sig=sig)
    if sig == signal.SIGINT:
        assert_interrupted(code, err)
    else:
        assert code == EXIT_TERMINATED and "Traceback" not in err, err
        assert err.strip().splitlines() == [
            "error: terminated; finished jobs are kept, rerun to resume"
        ]
    assert not (jobs / "filtered").exists()  # (its folder went with its files)
    assert temporaries(tmp_path) == []


@posix_only
def test_an_idle_pool_worker_outlives_sigint_and_sigterm() -> None:
    """A signal to an idle worker leaves it waiting for the next job (the parent decides)."""
    from concurrent.futures import ProcessPoolExecutor

    from occfuse.pipeline import execute

    with ProcessPoolExecutor(1, initializer=execute._idle_worker) as pool:
        pid = pool.submit(os.getpid).result(timeout=30)
        for sig in (signal.SIGTERM, signal.SIGINT):
            os.kill(pid, sig)
        time.sleep(0.3)
        assert pool.submit(os.getpid).result(timeout=30) == pid


@posix_only
def test_a_job_a_worker_takes_after_the_interrupt_is_dropped_unstarted(tmp_path: Path) -> None:
    """The pool hands a submitted job to a worker before it runs; one taken after Ctrl-C (the
    idle worker ignored the signal) must not run to the end and leave its folder behind."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from occfuse.pipeline import execute

    stop = multiprocessing.Event()
    with ProcessPoolExecutor(1, initializer=execute._idle_worker, initargs=(stop,)) as pool:
        mark = tmp_path / "ran"
        assert pool.submit(execute._interruptible, Path.touch, mark).result(timeout=30) is None
        assert mark.exists()
        mark.unlink()
        stop.set()
        with pytest.raises(KeyboardInterrupt):
            pool.submit(execute._interruptible, Path.touch, mark).result(timeout=30)
        assert not mark.exists()


@posix_only
def test_a_signalled_idle_worker_waits_for_the_parents_decision(tmp_path: Path) -> None:
    """Ctrl-C reached an idle worker just before it took a job, and the parent had not yet set
    its stop: the worker waits for it and drops the job. A signal to the worker alone (the
    parent never sets stop) delays its next job, no more."""
    import multiprocessing
    import threading
    from concurrent.futures import ProcessPoolExecutor

    from occfuse.pipeline import execute

    stop = multiprocessing.Event()
    with ProcessPoolExecutor(1, initializer=execute._idle_worker, initargs=(stop,)) as pool:
        pid = pool.submit(os.getpid).result(timeout=30)
        mark = tmp_path / "ran"
        os.kill(pid, signal.SIGINT)  # alone: the batch goes on
        time.sleep(0.2)
        pool.submit(execute._interruptible, Path.touch, mark).result(timeout=30)
        assert mark.exists()
        mark.unlink()
        os.kill(pid, signal.SIGINT)  # the group's Ctrl-C; the parent decides 0.3 s later
        time.sleep(0.2)
        threading.Timer(0.3, stop.set).start()
        with pytest.raises(KeyboardInterrupt):
            pool.submit(execute._interruptible, Path.touch, mark).result(timeout=30)
        assert not mark.exists()


# ---------------------------------------------------------------------------------------------
# In process: interrupted or failing between two outputs of one command.


def build_grid_args(tmp_path: Path, *extra: str) -> list[str]:
    return [
        "build-grid",
        str(SAMPLES / "normal.mcap"),
        "--sensor",
        "laser",
        "--resolution",
        "0.2",
        "-o",
        str(tmp_path / "g.npz"),
        "--png",
        str(tmp_path / "g.png"),
        "--map-yaml",
        str(tmp_path / "m.yaml"),
        "--mcap-out",
        str(tmp_path / "g.mcap"),
        *extra,
    ]


def fail_last_output(monkeypatch: pytest.MonkeyPatch, error: BaseException) -> None:
    """Make the last output of build-grid (``--mcap-out``) raise ``error``."""

    def save_grid_mcap(*args: object, **kwargs: object) -> None:
        raise error

    monkeypatch.setattr("occfuse.io.grid_mcap.save_grid_mcap", save_grid_mcap)  # (imported on use)


@pytest.mark.parametrize(
    ("error", "code"),
    [(KeyboardInterrupt(), EXIT_INTERRUPTED), (GridError("disk on fire"), EXIT_DATA)],
    ids=["interrupt", "error"],
)
def test_outputs_written_before_the_failure_are_removed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, error: BaseException, code: int
) -> None:
    fail_last_output(monkeypatch, error)
    result = CliRunner().invoke(cli, build_grid_args(tmp_path))
    assert result.exit_code == code, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert list(tmp_path.iterdir()) == []  # g.npz, g.png + g.yaml, m.yaml + m.pgm were written


def test_files_replaced_before_the_failure_are_restored(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert CliRunner().invoke(cli, build_grid_args(tmp_path)).exit_code == 0
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    fail_last_output(monkeypatch, KeyboardInterrupt())
    args = build_grid_args(tmp_path, "--overwrite")
    args[args.index("0.2")] = "0.1"  # another grid than the one on disk
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == EXIT_INTERRUPTED, result.stderr
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_plan_outputs_before_a_failing_mcap_are_removed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``plan``'s last output (``--mcap-out``) interrupted: the path, CSV and images go too."""

    def save_plan_mcap(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr("occfuse.io.grid_mcap.save_plan_mcap", save_plan_mcap)
    args = ["plan", str(SAMPLES / "doorway.pattern.npz"), "--start", "3.0,3.0", "--goal"]
    args += ["3.0,7.2", "-o", str(tmp_path / "p.json"), "--csv", str(tmp_path / "p.csv")]
    args += ["--png", str(tmp_path / "p.png"), "--potential", str(tmp_path / "u.png")]
    result = CliRunner().invoke(cli, [*args, "--mcap-out", str(tmp_path / "p.mcap")])
    assert result.exit_code == EXIT_INTERRUPTED, result.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_successful_overwrite_keeps_no_backup(tmp_path: Path) -> None:
    assert CliRunner().invoke(cli, build_grid_args(tmp_path)).exit_code == 0
    args = build_grid_args(tmp_path, "--overwrite")
    args[args.index("0.2")] = "0.1"
    assert CliRunner().invoke(cli, args).exit_code == 0
    assert temporaries(tmp_path) == []
    assert load_grid(tmp_path / "g.npz").spec.resolution_m == 0.1
    assert np.isclose(load_grid(tmp_path / "m.yaml").spec.resolution_m, 0.1)


SCRIPT = Path(sys.executable).with_name("occfuse")


def mapped(pid: int, library: str) -> Callable[[], bool]:
    """Whether process ``pid`` has loaded a shared library whose name holds ``library``."""

    def check() -> bool:
        try:
            return library in Path(f"/proc/{pid}/maps").read_text()
        except OSError:
            return False

    return check


@posix_only
@needs_proc
@pytest.mark.parametrize("how", ["console script", "python -m occfuse"])
@pytest.mark.parametrize("delay", [0.0, 0.05, 0.1])
@pytest.mark.slow
def test_interrupted_while_starting_up(tmp_path: Path, delay: float, how: str) -> None:
    """Ctrl-C while the command is still importing its libraries: the same one line, exit 130.

    The interrupt comes ``delay`` after numpy is loaded, which happens inside the command
    function, within the error boundary (past the interpreter's own start-up and the light
    registration of the commands, see tests/test_startup.py).
    """
    if how == "console script":
        if not SCRIPT.is_file():
            pytest.skip("the occfuse console script is not installed")
        argv, env = [str(SCRIPT)], None
    else:
        argv = [sys.executable, "-m", "occfuse"]
        env = {
            **os.environ,
            "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
        }
    proc = subprocess.Popen(
        [*argv, "info", str(SAMPLES / "normal.mcap")],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=_default_sigint,
    )
    wait_until(proc, mapped(proc.pid, "_multiarray_umath"))
    time.sleep(delay)
    if proc.poll() is not None:
        pytest.skip("the command had finished already")
    assert_interrupted(*interrupt(proc))


def test_an_interrupt_while_loading_the_commands_is_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import builtins

    from occfuse.cli import entry

    monkeypatch.setattr(sys, "unraisablehook", sys.unraisablehook)  # restored after main()

    real_import = builtins.__import__

    def interrupted(name: str, *args: object, **kwargs: object) -> object:
        if name == "occfuse.cli.main":
            raise KeyboardInterrupt
        return real_import(name, *args, **kwargs)  # type: ignore[arg-type]

    def leave(code: int) -> None:  # os._exit, without ending the test run
        raise SystemExit(code)

    monkeypatch.setattr(entry.os, "_exit", leave)
    monkeypatch.setattr(builtins, "__import__", interrupted)
    with pytest.raises(SystemExit) as exit_:
        entry.main()
    assert exit_.value.code == EXIT_INTERRUPTED
    assert capsys.readouterr().err == "error: interrupted; no output was written\n"


@posix_only
def test_ctrl_c_while_loading_the_commands_is_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A real SIGINT while ``occfuse.cli.main`` is imported: the one line and exit 130."""
    import builtins

    from occfuse.cli import entry

    real_import = builtins.__import__

    def signalled(name: str, *args: object, **kwargs: object) -> object:
        if name == "occfuse.cli.main":
            os.kill(os.getpid(), signal.SIGINT)
        return real_import(name, *args, **kwargs)  # type: ignore[arg-type]

    def leave(code: int) -> None:
        raise SystemExit(code)

    monkeypatch.setattr(sys, "unraisablehook", sys.unraisablehook)
    monkeypatch.setattr(entry.os, "_exit", leave)
    monkeypatch.setattr(builtins, "__import__", signalled)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with pytest.raises(SystemExit) as exit_:
        entry.main()
    assert exit_.value.code == EXIT_INTERRUPTED
    assert capsys.readouterr().err == "error: interrupted; no output was written\n"


def _collected(callback: Callable[[object], None]) -> None:
    """Make an object with a weakref ``callback`` and drop it (Python runs the callback)."""

    class Lock:
        pass

    lock = Lock()
    ref = weakref.ref(lock, callback)
    del lock
    assert ref() is None


def test_an_interrupt_swallowed_by_a_callback_is_raised_again(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A KeyboardInterrupt in a weakref callback (as in importlib's module-lock cleanup) is
    ignored by Python; the console script's hook raises it again in the main thread."""
    from occfuse.cli import entry

    others: list[type[BaseException] | None] = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: others.append(u.exc_type))
    entry.raise_swallowed_interrupts()

    def interrupted(ref: object) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _collected(interrupted)
        for _ in range(500):  # the interrupt is raised again meanwhile (after 10 ms)
            time.sleep(0.01)

    def failing(ref: object) -> None:
        raise ValueError("not an interrupt")

    _collected(failing)
    assert others == [ValueError]  # other unraisable errors go to the hook installed before


def test_an_interrupt_while_parsing_the_options_is_one_line(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Not click's "Aborted!" and exit 1."""

    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(click.Command, "parse_args", interrupted)
    result = CliRunner().invoke(cli, ["info", str(SAMPLES / "normal.mcap")])
    assert result.exit_code == EXIT_INTERRUPTED
    assert result.stderr == "error: interrupted; no output was written\n"


@pytest.mark.parametrize("late", [KeyboardInterrupt, Terminated], ids=["ctrl-c", "sigterm"])
def test_an_interrupt_once_the_outputs_are_committed_does_not_fail_the_command(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, late: type[BaseException]
) -> None:
    """After the command returned, its outputs are whole and kept: exit 0, no error line (it
    said "no output was written" and exited 130 while every file was there)."""
    from occfuse.io.atomic import OutputGroup

    release = OutputGroup.release

    def interrupted_release(self: OutputGroup) -> None:
        release(self)
        raise late()

    monkeypatch.setattr(OutputGroup, "release", interrupted_release)
    result = CliRunner().invoke(cli, build_grid_args(tmp_path))
    assert result.exit_code == 0, result.stderr
    assert "error" not in result.stderr
    for name in ("g.npz", "g.png", "m.yaml", "g.mcap"):
        assert (tmp_path / name).is_file()
    load_grid(tmp_path / "g.npz")


ESCAPED = """\
import ctypes, sys
import occfuse.stages.info as loginfo

def log_info(*args, **kwargs):
    # a KeyboardInterrupt escapes code run by PyRun_String (as during numpy's import), then
    # reaches the command
    ctypes.pythonapi.PyRun_SimpleStringFlags(b"raise KeyboardInterrupt", None)
    raise KeyboardInterrupt

loginfo.log_info = log_info
sys.argv = ["occfuse", "info", sys.argv[1]]
from occfuse.cli.entry import main
main()
"""


@posix_only
def test_an_interrupt_inside_an_import_still_exits_130(tmp_path: Path) -> None:
    """Under ``python -m``, CPython would end the process by SIGINT (-2) after such an
    interrupt, whatever the exit code."""
    (tmp_path / "mod").mkdir()
    (tmp_path / "mod" / "escaped_interrupt.py").write_text(ESCAPED)
    out = tmp_path / "out"
    out.mkdir()
    path = [str(ROOT), str(tmp_path / "mod"), os.environ.get("PYTHONPATH")]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, path))}
    done = subprocess.run(
        [sys.executable, "-m", "escaped_interrupt", str(SAMPLES / "normal.mcap")],
        cwd=out,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == EXIT_INTERRUPTED, done.stderr
    assert done.stderr.splitlines()[-1] == "error: interrupted; no output was written"
    assert list(out.iterdir()) == []


def test_an_error_caused_by_an_interrupt_is_an_interrupt(monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C inside a class definition being imported surfaces as a RuntimeError from it."""

    def interrupted(*args: object, **kwargs: object) -> None:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as err:
            raise RuntimeError("Error calling __set_name__ on 'Field' instance") from err

    monkeypatch.setattr("occfuse.stages.info.log_info", interrupted)
    result = CliRunner().invoke(cli, ["info", str(SAMPLES / "normal.mcap")])
    assert result.exit_code == EXIT_INTERRUPTED
    assert result.stderr == "error: interrupted; no output was written\n"
