"""``mavframes info``: what each log holds and what can be derived from it (no Rerun needed)."""

from __future__ import annotations

from typing import Annotated

import typer

from mavframes.cli.common import (
    ConfigOpt,
    End,
    Logs,
    Start,
    WindSource,
    check_logs,
    out,
    read_flight,
    settings,
    user_errors,
)

EPILOG = (
    "Examples: mavframes info flight.tlog; mavframes info a.tlog b.bin --json;"
    " mavframes info flight.bin --all-flags"
)

Json = Annotated[
    bool,
    typer.Option(
        "--json", help="The same report as JSON on stdout (every flag; null where undefined)."
    ),
]
AllFlags = Annotated[
    bool,
    typer.Option(
        "--all-flags",
        help="List every span of every flag (by default a flag raised more than once is one"
        " line: count, total time, first and last).",
    ),
]


def info(
    logs: Logs,
    start: Start = None,
    end: End = None,
    json_out: Json = False,
    all_flags: AllFlags = False,
    config: ConfigOpt = None,
    wind_source: WindSource = None,
) -> None:
    """What logs hold: vehicles, the flight's story, message rates, damage per sender, what can
    be derived."""
    with user_errors():
        check_logs(logs)
        cfg = settings(config, wind_source)
        from mavframes.checks import check_vehicles
        from mavframes.report import json_ready, report, report_dict

        docs = []
        for log in logs:
            flight = read_flight(log, cfg, start, end)
            flags = check_vehicles(flight.vehicles, cfg.checks)
            if json_out:
                docs.append(report_dict(flight, flags))
            else:
                report(out, flight, flags, all_flags)
        if json_out:
            import json

            print(json.dumps(json_ready({"logs": docs}), indent=1, allow_nan=False))
