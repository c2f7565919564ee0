"""The ``mavframes`` command line: one module per command, each parsing, calling and printing.

The work is elsewhere: :mod:`mavframes.pipeline` (replay), :mod:`mavframes.live` (the live
loop), :mod:`mavframes.sinks.record` (recording a flight), :mod:`mavframes.report` (the
summary and ``info``). :mod:`mavframes.cli.common` holds the shared options and the one-line
errors (exit status 2).
"""

from __future__ import annotations

from typing import Annotated

import typer

from mavframes.cli import batch, demo, export, info, live, replay, simulate

app = typer.Typer(
    name="mavframes",
    help="Coordinate frames of a fixed-wing UAV from its MAVLink telemetry (Beard & McLain ch. 2),"
    " in the Rerun viewer.",
    no_args_is_help=True,
    add_completion=False,
    # Help is plain text: "[s]", "[m/s]" and "[link]" in option help are units and config
    # sections, not markup (rich's markup mode would eat them).
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        from mavframes import __version__

        typer.echo(f"mavframes {__version__}")
        raise typer.Exit()


@app.callback()
def _options(
    version: Annotated[
        bool,
        typer.Option(
            "--version", help="Print the version and exit.", callback=_version, is_eager=True
        ),
    ] = False,
) -> None:
    """Coordinate frames of a fixed-wing UAV from its MAVLink telemetry (Beard & McLain ch. 2),
    in the Rerun viewer."""


for _module in (replay, live, export, info, batch, simulate, demo):
    _name = _module.__name__.rsplit(".", 1)[1]
    app.command(_name, epilog=_module.EPILOG)(getattr(_module, _name))


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point.

    A usage error (unknown option, a value outside its choices or range) is one line on stderr
    and exit status 2, like every other bad input.
    """
    # typer (0.29) carries its own click; its usage error is what the parser raises.
    from typer._click.exceptions import NoArgsIsHelpError, UsageError

    from mavframes.cli.common import err

    try:
        code = app(args=argv, prog_name="mavframes", standalone_mode=False)
    except NoArgsIsHelpError as e:  # plain `mavframes`: the help
        err.print(e.format_message(), markup=False, highlight=False)
        raise SystemExit(2) from None
    except UsageError as e:
        err.print(f"mavframes: {e.format_message()}", markup=False, highlight=False)
        raise SystemExit(2) from None
    except typer.Abort:
        code = 130
    if code == 130:  # Ctrl-C before the run had its own handlers (typer returns 130)
        err.print("mavframes: interrupted")
    raise SystemExit(code if isinstance(code, int) else 0)
