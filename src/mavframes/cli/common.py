"""What the commands share: the consoles, one-line errors, progress, options and sinks.

Every command exits 0 on success and 2 on bad input, with a one-line reason on stderr; long
work shows a progress bar with ETA on stderr and ends with a short summary on stdout.
"""

from __future__ import annotations

import dataclasses
import enum
import errno
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, NoReturn

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    Progress,
    TaskProgressColumn,
    TextColumn,
    TimeRemainingColumn,
)

from mavframes.config import Config, load_config
from mavframes.errors import UserError
from mavframes.ingest.align import WIND_SOURCE_CHOICES, AlignConfig
from mavframes.ingest.logs.sources import FORMATS
from mavframes.settings import allowed, field_of
from mavframes.sinks import GRPC_PORT, WEB_PORT
from mavframes.text import for_markup

if TYPE_CHECKING:
    from mavframes.pipeline import Flight
    from mavframes.sim import SimConfig
    from mavframes.sinks.rerun_open import OpenRecording
    from mavframes.tables import Derived


class _Console(Console):
    """rich's console, but a closed stdout is a :class:`BrokenPipeError` for
    :mod:`mavframes.cli.exits` to end the command quietly (rich's own ends it with status 1)."""

    def on_broken_pipe(self) -> None:
        raise BrokenPipeError(errno.EPIPE, "the reader of stdout is gone")


err = _Console(stderr=True, highlight=False, soft_wrap=True)
out = _Console(highlight=False, soft_wrap=True)


#: True while a command runs as the program itself (``mavframes ...``, set by
#: :func:`mavframes.cli.main` when it parses ``sys.argv``), False when called with arguments
#: from Python (tests, scripts): process-wide shortcuts are taken only when True.
AS_PROGRAM = False


class BadInput(UserError):
    """Input the user can fix, found by the command line itself: one line, exit status 2."""


def fail(message: str, code: int = 2) -> NoReturn:
    err.print(f"[bold red]mavframes:[/] {for_markup(message)}", soft_wrap=True)
    raise typer.Exit(code)


@contextmanager
def user_errors() -> Iterator[None]:
    """Turn every :class:`~mavframes.errors.UserError` (and a file that is missing, a folder or
    not readable) into one line on stderr and the error's exit status (2)."""
    try:
        yield
    except UserError as e:
        fail(str(e), e.exit_code)
    except FileNotFoundError as e:
        fail(f"no such file: {e.filename}")
    except IsADirectoryError as e:
        fail(f"is a directory, not a file: {e.filename}")
    except PermissionError as e:
        fail(f"permission denied: {e.filename}")


def say(line: str) -> None:
    """A progress line on stderr (e.g. "listening on ...", "serving ...")."""
    err.print(line)


def progress_bar() -> Progress:
    """The progress bar of long work, on stderr; none when stderr is not a terminal (a log file
    or a pipe gets no redrawn lines and no blank line where the bar was)."""
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TaskProgressColumn(),
        TimeRemainingColumn(),
        console=err,
        transient=True,
        disable=not err.is_terminal,
    )


# -- options shared by several commands ------------------------------------------------------

Overwrite = Annotated[
    bool,
    typer.Option(
        "--overwrite",
        help="Replace output files that are already there (a symbolic link is replaced, never"
        " its target). Without it an existing output is refused before anything is opened.",
    ),
]
ConfigOpt = Annotated[
    Path | None,
    typer.Option(
        "--config",
        help="Settings file (TOML) with any of the keys of the built-in defaults, which are"
        " listed in default.toml inside the installed package (mavframes/default.toml)."
        " Default: the built-in settings.",
    ),
]
#: The ``--wind-source`` choices as an enum, so that typer checks them and help lists them.
WindSourceChoice = enum.Enum(  # type: ignore[misc]
    "WindSourceChoice", {c: c for c in WIND_SOURCE_CHOICES}, type=str
)
WindSource = Annotated[
    WindSourceChoice | None,
    typer.Option(
        "--wind-source",
        help="Overrides [align] wind_source: "
        + allowed(field_of(AlignConfig, "wind_source")).removeprefix("one of ")
        + " (auto: the autopilot's WIND, else WIND_COV, else the estimate).",
        case_sensitive=True,
        show_default=False,
    ),
]
Logs = Annotated[
    list[Path],
    typer.Argument(
        help="One or more logs, recognised by content: "
        + ", ".join(fmt.description for fmt in FORMATS)
        + ".",
        show_default=False,
    ),
]
Start = Annotated[
    float | None,
    typer.Option("--start", help="Begin this many seconds after the log's start.", min=0),
]
End = Annotated[
    float | None,
    typer.Option("--end", help="Stop this many seconds after the log's start.", min=0),
]

SimDuration = Annotated[float, typer.Option("--duration", help="Flight time [s].", min=1.0)]
WindSpeed = Annotated[float, typer.Option("--wind-speed", help="Wind speed [m/s].", min=0.0)]
WindFrom = Annotated[
    float,
    typer.Option(
        "--wind-from", help="Direction the wind comes FROM [deg, 0 = north].", min=0.0, max=360.0
    ),
]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Sinks:
    """Where a command's recording goes (the ``--rrd/--spawn/--serve/--connect`` options, see
    :class:`~mavframes.cli.shared_options.SinkOptions`)."""

    rrd: Path | None = None
    spawn: bool = False
    serve: bool = False
    bind: str = "127.0.0.1"
    grpc_port: int = GRPC_PORT
    web_port: int = WEB_PORT
    connect: str | None = None
    spawn_fallback: Path | None = None  # --spawn without a display records here (None: dated)
    overwrite: bool = False  # replace an .rrd file already there (--overwrite)

    @property
    def any(self) -> bool:
        return bool(self.rrd or self.spawn or self.serve or self.connect)

    def check(self, option: str = "--rrd") -> None:
        """Refuse an ``.rrd`` file already there (without ``overwrite``) before the run: the
        ``--rrd`` path (named ``option`` in the message), or the file ``--spawn`` records to
        without a display."""
        path = self.rrd
        if path is None and self.spawn and self.spawn_fallback is not None:
            from mavframes.sinks.rerun_open import has_display

            path = None if has_display() else self.spawn_fallback
        if path is not None:
            check_output(path, option if self.rrd else "the recording", self.overwrite)


def settings(config: Path | None, wind_source: str | None = None) -> Config:
    """The configuration file (or the defaults) with command-line overrides applied."""
    cfg = load_config(config)
    wind_source = getattr(wind_source, "value", wind_source)  # a WindSourceChoice
    if wind_source is not None:
        cfg = dataclasses.replace(cfg, align=override(cfg.align, "--wind-source", wind_source))
    return cfg


def override(section, option: str, value, key: str | None = None):
    """``section`` with the command-line ``option`` given for its ``key`` (the option's name),
    validated by the section itself: a bad value is :class:`BadInput` naming the option."""
    key = key or option.removeprefix("--").replace("-", "_")
    try:
        return dataclasses.replace(section, **{key: value})
    except ValueError as e:
        f = field_of(type(section), key)
        if allowed(f) != "any value":
            raise BadInput(f"{option} must be {allowed(f)}, not {value!r}") from None
        raise BadInput(str(e)) from None  # the part's own check, which names what is wrong


def open_sinks(sinks: Sinks, live: bool = False) -> OpenRecording:
    """Open the recording and say where it goes; ``live``: a run of unknown length, whose
    ``.rrd`` has no footer (:func:`~mavframes.sinks.rerun_open.open_recording`)."""
    from mavframes.sinks.rerun_open import open_recording

    opened = open_recording(
        "mavframes", rrd_path=sinks.rrd, spawn=sinks.spawn, serve=sinks.serve, bind=sinks.bind,
        grpc_port=sinks.grpc_port, web_port=sinks.web_port, connect_url=sinks.connect,
        spawn_fallback_rrd=sinks.spawn_fallback, overwrite=sinks.overwrite, footer=not live,
        stderr=sys.stderr,
    )  # fmt: skip
    for what, where in (
        ("recording to", opened.rrd_path),
        ("web viewer at", opened.web_url),
        ("gRPC server at", opened.grpc_url if sinks.serve else None),
    ):
        if where:
            say(f"{what} {for_markup(str(where))}")
    return opened


def rerun_command() -> str:
    """How to start the viewer from here: ``rerun`` if on PATH, else the one beside Python."""
    import shutil

    beside = Path(sys.executable).parent / "rerun"
    found = shutil.which("rerun")
    if found and Path(found).resolve() == beside.resolve():
        return "rerun"
    return str(beside) if beside.exists() else "rerun"


def print_written(opened: OpenRecording) -> None:
    """Say where the recording is; a write error of its ``.rrd`` file is raised instead
    (:class:`~mavframes.sinks.rerun_open.SinkError`, one line): call it after the export."""
    opened.check()
    if opened.rrd_path:
        path = for_markup(str(opened.rrd_path))
        out.print(f"wrote {path}\nopen it with:  {for_markup(rerun_command())} {path}")


def check_log(path: Path) -> None:
    """Refuse a log argument that names nothing or a directory (before any work is done)."""
    if not path.exists():
        raise BadInput(f"no such file: {path}")
    if path.is_dir():
        raise BadInput(f"{path} is a directory, not a log file")


def check_output(path: Path, option: str, overwrite: bool) -> None:
    """Refuse ``option path`` before the run if it would replace something without
    ``overwrite`` (:func:`~mavframes.sinks.output_files.refusal`); nothing is created."""
    from mavframes.sinks.output_files import refusal

    reason = refusal(path, option, overwrite)
    if reason is not None:
        raise BadInput(reason)


def replace_outputs(outputs: list[tuple[str, Path]], overwrite: bool) -> None:
    """:func:`check_output` of every ``(option, path)``, then (``overwrite``) remove a symbolic
    link at each path, for writers that open the path as it is: the new file replaces the link,
    not its target."""
    from mavframes.sinks.output_files import unlink_symlink

    for option, path in outputs:
        check_output(path, option, overwrite)
    if overwrite:
        for _, path in outputs:
            unlink_symlink(path)


def check_table_path(path: Path, option: str, overwrite: bool = False) -> None:
    """Check an export path before the run (nothing is created or truncated)."""
    from mavframes.sinks.export import ExportError, check_export_path

    if path.suffix.lower() not in (".parquet", ".csv"):
        raise BadInput(f"{option} {path}: use a .parquet or .csv file name")
    check_output(path, option, overwrite)
    try:
        check_export_path(path)
    except ExportError as e:
        raise BadInput(f"{option}: {e}") from None


def positive(value: float | None, option: str, what: str = "number") -> None:
    if value is not None and not value > 0:
        raise BadInput(f"{option} must be a positive {what}")


def skip_pandas_probe() -> None:
    """Run as the program, keep pyarrow from importing pandas it will never need
    (:mod:`mavframes.sinks.pandas_probe`; for commands that hand pyarrow no pandas objects)."""
    if AS_PROGRAM:
        from mavframes.sinks.pandas_probe import skip_pandas_probe as skip

        skip()


def read_flight(
    log: Path, cfg: Config, start_s: float | None = None, end_s: float | None = None
) -> Flight:
    """Read (any format), align and derive a log, with a progress bar on stderr."""
    from mavframes.pipeline import read_log

    check_log(log)
    with progress_bar() as bar:
        task = bar.add_task(f"reading {for_markup(log.name)}", total=max(log.stat().st_size, 1))
        return read_log(
            log, cfg, start_s, end_s,
            progress=lambda done, total: bar.update(task, completed=done, total=total),
        )  # fmt: skip


def check_logs(logs: list[Path]) -> None:
    """Every input exists and is a file, and no two share a name (outputs are named after them)."""
    for log in logs:
        check_log(log)
    names = [log.name for log in logs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise BadInput(f"two inputs are named {twice[0]}: outputs are named after the inputs")


def write_export(
    tables: list[Derived], path: Path, modes=None, metadata: dict[str, str] | None = None
) -> None:
    """Write the export (atomically: see :func:`~mavframes.sinks.export.write_table`)."""
    from mavframes.sinks.export import write_table

    existed = path.exists()
    table = write_table(tables, path, modes, metadata=metadata)
    replaced = " (replaced the existing file)" if existed else ""
    shown = for_markup(str(path))
    out.print(f"wrote {shown}: {table.num_rows} rows, {table.num_columns} columns{replaced}")


def finish_export(session, path: Path, metadata: dict[str, str] | None = None) -> None:
    """Complete a live session's streamed export (:class:`~mavframes.sinks.export.ExportStream`)."""
    existed = path.exists()
    rows, columns = session.write_export(metadata)
    replaced = " (replaced the existing file)" if existed else ""
    out.print(f"wrote {for_markup(str(path))}: {rows} rows, {columns} columns{replaced}")


def sim_config(
    duration: float, wind_speed: float, wind_from: float, veer: float, plan: str, sysid: int
) -> SimConfig:
    """The simulator's settings from the command line; a bad value is :class:`BadInput`."""
    from mavframes.sim import SimConfig

    try:
        return SimConfig(
            duration_s=duration, wind_speed_mps=wind_speed, wind_from_deg=wind_from,
            wind_veer_deg_per_min=veer, plan=plan, sysid=sysid,
        )  # fmt: skip
    except ValueError as e:
        raise BadInput(str(e)) from None
