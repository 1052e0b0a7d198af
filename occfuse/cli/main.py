"""The ``occfuse`` group: logging from -v/-q, and the one error boundary.

Errors a user can cause (:class:`~occfuse.errors.OccfuseError`) become one line on stderr,
``error: <file>: <what> (<what to do>)``, and their exit code; anything else is a bug, reported
in one line with a traceback under ``-v``. An interrupt exits 130. Outputs are atomic, and a
command's outputs as a whole: when it fails or is interrupted after writing some of them, those
are removed and the files they replaced restored (but ``run`` keeps its finished jobs, and
``plan`` its path file when no path is found).
"""

from __future__ import annotations

import logging
import signal
import sys
import threading
import traceback
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any, NoReturn

import click

from occfuse.errors import (
    EXIT_DATA,
    EXIT_INTERRUPTED,
    EXIT_NO_PATH,
    EXIT_TERMINATED,
    EXIT_USAGE,
    OccfuseError,
    Terminated,
    escape,
    os_error,
)
from occfuse.io.atomic import output_group

EPILOG = """\b
Examples:
  occfuse info sample_logs/normal.mcap
  occfuse simulate configs/worlds/doorway.yaml -o doorway.mcap --preview doorway.png
  occfuse build-grid sample_logs/low_obstacles.mcap --sensor sonar --sensor laser \\
      --filter-sonar-with-laser -o grid.npz --png grid.png

Exit codes: 0 success, 1 data or processing error, 2 usage or configuration error,
3 no path found (plan), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM).
"""


_RESUMABLE = {"run"}  # commands whose finished outputs are kept when they fail or are interrupted


def _raise_terminated(signum: int, frame: Any) -> None:
    raise Terminated()


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` while the command runs (main thread only: a test
    runner calling the group from another thread keeps its own handling)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _usage_line(err: click.ClickException, ctx: click.Context | None) -> str:
    """Click's error as the one line of every other error: ``error: <what> (<what to do>)``."""
    what = " ".join(err.format_message().split())
    what = what[:-1] if what.endswith(".") else what
    if isinstance(err, click.UsageError) and ctx is not None:
        return escape(f"error: {ctx.command_path}: {what} (see {ctx.command_path} --help)")
    return escape(f"error: {what}")


class _Group(click.Group):
    """A click group whose ``invoke`` is the error boundary of every command."""

    finished = False  # the command returned: its outputs are committed

    def main(  # type: ignore[override]
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        **extra: Any,
    ) -> Any:
        """Click's ``main``, with its usage errors (a bad option value, a missing argument, an
        unknown option) as one ``error:`` line and exit code 2 instead of the Usage block, and
        SIGTERM handled as an interrupt."""
        self.finished = False
        if not standalone_mode:
            with _sigterm_as_interrupt():
                return super().main(args, prog_name, complete_var, False, **extra)
        try:
            with _sigterm_as_interrupt():
                rv = super().main(args, prog_name, complete_var, False, **extra)
        except click.exceptions.NoArgsIsHelpError as err:  # a bare group: its help, as click does
            err.show()
            sys.exit(err.exit_code)
        except click.ClickException as err:
            click.echo(_usage_line(err, getattr(err, "ctx", None)), err=True)
            sys.exit(EXIT_USAGE if isinstance(err, click.UsageError) else err.exit_code)
        except (click.Abort, Terminated) as err:
            if self.finished:  # after the command's outputs were committed: it succeeded
                sys.exit(0)
            self._interrupted_outside(err)
        sys.exit(rv if isinstance(rv, int) else 0)

    @staticmethod
    def _interrupted_outside(err: BaseException) -> NoReturn:
        """An interrupt outside the group's boundary (while the options are parsed)."""
        if isinstance(err, click.Abort):
            ended = _ended(err)
            click.echo(f"error: {ended}; no output was written", err=True)
            sys.exit(EXIT_TERMINATED if ended == "terminated" else EXIT_INTERRUPTED)
        click.echo("error: terminated; no output was written", err=True)
        sys.exit(EXIT_TERMINATED)

    def make_context(
        self,
        info_name: str | None,
        args: list[str],
        parent: click.Context | None = None,
        **extra: Any,
    ) -> click.Context:
        """Parse the group's options; Ctrl-C meanwhile is the one line and 130 (not "Aborted!")."""
        try:
            return super().make_context(info_name, args, parent, **extra)
        except KeyboardInterrupt as err:
            term = isinstance(err, Terminated)
            click.echo(f"error: {_ended(err)}; no output was written", err=True)
            raise click.exceptions.Exit(EXIT_TERMINATED if term else EXIT_INTERRUPTED) from None

    def resolve_command(
        self, ctx: click.Context, args: list[str]
    ) -> tuple[str | None, click.Command | None, list[str]]:
        name, cmd, rest = super().resolve_command(ctx, args)
        ctx.meta["occfuse.command"] = name
        return name, cmd, rest

    def invoke(self, ctx: click.Context) -> Any:
        with output_group() as outputs:
            try:
                rv = super().invoke(ctx)
                # done: an interrupt from here on (the outputs are kept) does not fail it
                self.finished = True
                return rv
            except BaseException as err:
                if _undo_outputs(ctx, err):
                    outputs.rollback()
                _report(ctx, err)
                raise


def _undo_outputs(ctx: click.Context, err: BaseException) -> bool:
    """Whether a failed command's outputs are removed: all or nothing, except where not.

    ``plan`` writes its path file before reporting no path (exit code 3); ``run`` keeps the
    jobs that finished, so that a rerun resumes.
    """
    if ctx.meta.get("occfuse.command") in _RESUMABLE:
        return False
    if isinstance(err, OccfuseError):
        return err.exit_code != EXIT_NO_PATH
    if isinstance(err, (click.exceptions.Exit, SystemExit)):
        code = err.exit_code if isinstance(err, click.exceptions.Exit) else err.code
        return code not in (0, None)
    return True


def _report(ctx: click.Context, err: BaseException) -> None:
    """The error boundary: one line on stderr and the exit code (raises click's Exit)."""
    if isinstance(err, OccfuseError):
        click.echo(f"error: {err}", err=True)
        _traceback_if_verbose(ctx)
        ctx.exit(err.exit_code)
    if _interrupted(err):
        kept = ctx.meta.get("occfuse.command") in _RESUMABLE
        click.echo(
            f"error: {_ended(err)}; "
            + ("finished jobs are kept, rerun to resume" if kept else "no output was written"),
            err=True,
        )
        _forget_the_interrupt()
        ctx.exit(EXIT_TERMINATED if _ended(err) == "terminated" else EXIT_INTERRUPTED)
    if isinstance(err, OSError) and err.filename is not None:  # an OS error no stage wrapped
        named = os_error(err)
        click.echo(f"error: {named}", err=True)
        _traceback_if_verbose(ctx)
        ctx.exit(named.exit_code)
    if isinstance(err, MemoryError):  # a grid or log too large for this machine: not a bug
        detail = _one_line(err)
        click.echo(
            f"error: out of memory{': ' + detail if detail else ''} (use a coarser resolution "
            "or a smaller grid extent)",
            err=True,
        )
        _traceback_if_verbose(ctx)
        ctx.exit(EXIT_DATA)
    if isinstance(err, Exception) and not isinstance(
        err, (click.exceptions.Exit, click.ClickException, click.Abort)
    ):  # the boundary for bugs
        click.echo(
            f"error: internal error: {type(err).__name__}: {escape(_one_line(err))} "
            "(this is a bug in occfuse; rerun with -v for the traceback and report it)",
            err=True,
        )
        _traceback_if_verbose(ctx)
        ctx.exit(EXIT_DATA)


def _ended(err: BaseException) -> str:
    """ "terminated" for SIGTERM (also as the cause of another error), else "interrupted"."""
    seen: set[int] = set()
    cause: BaseException | None = err
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, Terminated):
            return "terminated"
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    return "interrupted"


def _interrupted(err: BaseException) -> bool:
    """A KeyboardInterrupt, or an error raised because of one.

    An interrupt landing in an import can surface as another error with the interrupt as its
    cause: a RuntimeError from ``__set_name__`` while a class is created, a SystemError from an
    extension module.
    """
    if isinstance(err, (click.exceptions.Exit, click.ClickException, click.Abort)):
        return False
    seen: set[int] = set()
    cause: BaseException | None = err
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, KeyboardInterrupt):
            return True
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    return False


def _forget_the_interrupt() -> None:
    """Let the exit code 130 stand once an interrupt is handled.

    CPython remembers a KeyboardInterrupt that escaped code it ran by ``PyRun_String``, as
    happens during numpy's import (below scipy's), and under ``python -m`` then ends the process
    by SIGINT at exit, whatever the exit code. A Ctrl-C during a command's imports does that;
    running code the same way again clears the mark.
    """
    try:
        import ctypes

        ctypes.pythonapi.PyRun_SimpleStringFlags(b"", None)
    except (ImportError, AttributeError, OSError):  # pragma: no cover - not CPython
        pass


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split())


def _traceback_if_verbose(ctx: click.Context) -> None:
    if (ctx.obj or {}).get("verbose", 0) > 0:
        traceback.print_exc(file=sys.stderr)


def _setup_logging(verbose: int, quiet: int) -> None:
    level = logging.WARNING + 10 * (quiet - verbose)
    level = max(logging.DEBUG, min(logging.CRITICAL, level))
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_LowerFormatter("%(levelname)s: %(message)s"))
    root = logging.getLogger("occfuse")
    root.handlers[:] = [handler]
    root.setLevel(level)
    root.propagate = False


class _LowerFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        record.levelname = record.levelname.lower()
        return super().format(record)


def _show_version(ctx: click.Context, param: click.Parameter, value: bool) -> None:
    """``--version`` as click's version option prints it, looked up only when asked for."""
    if not value or ctx.resilient_parsing:
        return
    from occfuse import __version__

    click.echo(f"occfuse, version {__version__}", color=ctx.color)
    ctx.exit()


@click.group(cls=_Group, epilog=EPILOG, context_settings={"help_option_names": ["-h", "--help"]})
@click.option(
    "--version",
    is_flag=True,
    expose_value=False,
    is_eager=True,
    callback=_show_version,
    help="Show the version and exit.",
)
@click.option("-v", "--verbose", count=True, help="More messages (-vv for debug); tracebacks.")
@click.option("-q", "--quiet", count=True, help="Fewer messages (-qq: errors only).")
@click.pass_context
def cli(ctx: click.Context, verbose: int, quiet: int) -> None:
    """occfuse: occupancy grids from camera, sonar and laser logs, fused, planned and scored.

    Implements Štěpán, Kulich and Přeučil, "Robust Data Fusion with Occupancy Grid". Reads MCAP
    logs, rosbag2 folders and ROS 1 bags; writes grids as .npz, .png and ROS map_server map.yaml.
    """
    ctx.ensure_object(dict)
    ctx.obj["verbose"] = verbose
    _setup_logging(verbose, quiet)


def _register() -> None:
    from occfuse.cli import (
        build_grid,
        calibrate,
        evaluate,
        fuse,
        import_cmd,
        info,
        plan,
        run,
        simulate,
    )

    cli.add_command(info.info)
    cli.add_command(simulate.simulate)
    cli.add_command(calibrate.calibrate)
    cli.add_command(build_grid.build_grid)
    cli.add_command(fuse.fuse)
    cli.add_command(plan.plan)
    cli.add_command(evaluate.evaluate)
    cli.add_command(run.run)
    cli.add_command(import_cmd.import_group)


_register()


if __name__ == "__main__":  # pragma: no cover
    cli()
