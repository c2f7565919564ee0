"""The ``mavframes`` command line: one module per command, each parsing, calling and printing.

The work is elsewhere: :mod:`mavframes.pipeline` (replay), :mod:`mavframes.live` (the live
loop), :mod:`mavframes.sinks.record` (recording a flight), :mod:`mavframes.report` (the
summary and ``info``). :mod:`mavframes.cli.common` holds the shared options and the one-line
errors (exit status 2).
"""

from __future__ import annotations

import typer

from mavframes.cli import batch, demo, export, info, live, replay, simulate

app = typer.Typer(
    name="mavframes",
    help="Coordinate frames of a fixed-wing UAV from its MAVLink telemetry (Beard & McLain ch. 2),"
    " in the Rerun viewer.",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode="rich",
    context_settings={"help_option_names": ["-h", "--help"]},
)

for _module in (replay, live, export, info, batch, simulate, demo):
    _name = _module.__name__.rsplit(".", 1)[1]
    app.command(_name, epilog=_module.EPILOG)(getattr(_module, _name))


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point."""
    app(args=argv, prog_name="mavframes")
