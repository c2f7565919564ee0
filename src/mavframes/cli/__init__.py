"""The ``mavframes`` command line: one module per command, each parsing, calling and printing.

The work is elsewhere: :mod:`mavframes.pipeline` (replay), :mod:`mavframes.live` (the live
loop), :mod:`mavframes.sinks.record` (recording a flight), :mod:`mavframes.report` (the
summary and ``info``). :mod:`mavframes.cli.common` holds the options several commands take and
the one-line errors (every :class:`~mavframes.errors.UserError`, exit status 2);
:mod:`mavframes.cli.shared_options` the options ``live``, ``replay`` and ``demo`` share;
:mod:`mavframes.cli.exits` how a command ends on a signal or a closed stdout.

A command's module is imported only when that command runs (or when help lists them all):
``mavframes info`` loads neither the simulator nor the live link, nor Rerun.
"""

from __future__ import annotations

import copy
import importlib
import math
from collections.abc import Iterator, Mapping
from typing import Annotated

import typer
from typer.core import TyperGroup

#: The commands, in the order help lists them; each is the function of the same name in the
#: module of the same name under :mod:`mavframes.cli`, with that module's ``EPILOG``.
COMMANDS = ("replay", "live", "export", "info", "batch", "simulate", "demo")

#: What ``mavframes info`` on a ``.tlog`` never imports (top-level packages and modules, with
#: everything under them): its start-up on a small log stays close to Python's own with numpy
#: and pymavlink. Held by a test and by ``bench/bench_info_startup.py``.
INFO_DOES_NOT_IMPORT = (
    "rerun",  # the viewer's SDK: info draws nothing
    "pyarrow",  # tables are written by export, not info
    "pydantic",  # typer >= 0.29 coerces every parameter through it
    "pyulog",  # .ulg only
    "mavframes.sim",  # the simulator (simulate, demo)
    "mavframes.live",  # the live loop
    "mavframes.fleet",  # batch
)

#: Help is plain text: "[s]", "[m/s]" and "[link]" in option help are units and config
#: sections, not markup (rich's markup mode would eat them).
_MARKUP = None


def _load_command(name: str):
    """The click command of ``mavframes NAME``, built by typer from its module's function."""
    from mavframes.cli.exits import ending

    module = importlib.import_module(f"mavframes.cli.{name}")
    one = typer.Typer(add_completion=False, rich_markup_mode=_MARKUP)
    one.command(name, epilog=module.EPILOG)(ending(name, getattr(module, name)))
    command = typer.main.get_command(one)
    for param in command.params:
        if getattr(param.type, "name", None) in ("float", "float range"):
            param.type = _finite(param.type)
    return command


def _finite(number):
    """The click type of a number option (a range or any float) refusing NaN and infinities
    too, a usage error like any value out of range: a range alone lets NaN through (every
    comparison with it is false)."""

    class Finite(type(number)):
        def convert(self, value, param, ctx):
            x = super().convert(value, param, ctx)
            if not math.isfinite(x):
                self.fail(f"{value!r} is not a finite number.", param, ctx)
            return x

    finite = copy.copy(number)
    finite.__class__ = Finite
    return finite


class _LazyCommands(Mapping):
    """The group's commands by name, each built (its module imported) on first use."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self._names = names
        self._built: dict = {}

    def __getitem__(self, name: str):
        if name not in self._names:
            raise KeyError(name)
        if name not in self._built:
            self._built[name] = _load_command(name)
        return self._built[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


class _LazyGroup(TyperGroup):
    """typer's group with :data:`COMMANDS` loaded on demand (click's lazy-group pattern:
    ``list_commands`` names them all, ``get_command`` builds only the one asked for)."""

    def __init__(self, **attrs) -> None:
        super().__init__(**attrs)
        self.commands = _LazyCommands(COMMANDS)

    def list_commands(self, ctx) -> list[str]:
        return list(COMMANDS)


app = typer.Typer(
    cls=_LazyGroup,
    name="mavframes",
    help="Coordinate frames of a fixed-wing UAV from its MAVLink telemetry (Beard & McLain ch. 2),"
    " in the Rerun viewer.",
    add_completion=False,
    rich_markup_mode=_MARKUP,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        from mavframes import __version__

        typer.echo(f"mavframes {__version__}")
        raise typer.Exit()


@app.callback(invoke_without_command=True)
def _options(
    ctx: typer.Context,
    version: Annotated[
        bool,
        typer.Option(
            "--version", help="Print the version and exit.", callback=_version, is_eager=True
        ),
    ] = False,
) -> None:
    """Coordinate frames of a fixed-wing UAV from its MAVLink telemetry (Beard & McLain ch. 2),
    in the Rerun viewer."""
    if ctx.invoked_subcommand is None:  # plain `mavframes`: the help, on stderr, status 2
        from mavframes.cli.common import err

        err.print(ctx.get_help(), markup=False, highlight=False)
        raise typer.Exit(2)


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point.

    A usage error (unknown option, a value outside its choices or range) is one line on stderr
    and exit status 2, like every other bad input.

    Run as the program (``argv`` None), the objects left when the command is done are frozen
    out of the garbage collector (:func:`gc.freeze`): Python's last collection at exit would
    walk every one of them (numpy's, pymavlink's dialect, the tables), ~80 ms of a short
    ``info``. Every command has closed its outputs by then; the memory goes back with the process.
    It also tells the commands that they own the process (:data:`mavframes.cli.common.AS_PROGRAM`),
    and sets rerun-sdk's log filter before any command imports it
    (:func:`mavframes.sinks.quiet_rerun_log`: a live run's footer-less ``.rrd`` is on purpose).
    """
    if argv is None:
        from mavframes.sinks import quiet_rerun_log

        quiet_rerun_log()
    from mavframes.cli import common

    common.AS_PROGRAM = argv is None
    try:
        _main(argv)
    finally:
        if argv is None:
            import gc

            gc.freeze()


def _main(argv: list[str] | None) -> None:
    from mavframes.cli.common import err
    from mavframes.text import printable

    try:
        code = app(args=argv, prog_name="mavframes", standalone_mode=False)
    except typer.TyperException as e:  # the parser's usage errors (exit_code 2)
        err.print(f"mavframes: {printable(e.format_message())}", markup=False, highlight=False)
        raise SystemExit(e.exit_code) from None
    except typer.Abort:
        code = 130
    if code in (130, 143):  # a signal ended the command (cli.exits; typer returns 130 too)
        err.print("mavframes: " + ("interrupted" if code == 130 else "terminated"))
    raise SystemExit(code if isinstance(code, int) else 0)
