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

EPILOG = "Examples: mavframes info flight.tlog; mavframes info a.tlog b.bin --json"

Json = Annotated[bool, typer.Option("--json", help="The same report as JSON on stdout.")]


def info(
    logs: Logs,
    start: Start = None,
    end: End = None,
    json_out: Json = False,
    config: ConfigOpt = None,
    wind_source: WindSource = None,
) -> None:
    """What logs hold: vehicles, the flight's story, message rates, damage per sender, what can
    be derived."""
    with user_errors():
        check_logs(logs)
        cfg = settings(config, wind_source)
        from mavframes.checks import check_vehicles
        from mavframes.report import report, report_dict

        docs = []
        for log in logs:
            flight = read_flight(log, cfg, start, end)
            flags = check_vehicles(flight.vehicles, cfg.checks)
            if json_out:
                docs.append(report_dict(flight, flags))
            else:
                report(out, flight, flags)
        if json_out:
            import json

            print(json.dumps({"logs": docs}, indent=1, allow_nan=False, default=_plain))


def _plain(x):
    """numpy scalars and NaN in the JSON: numbers, or null."""
    import math

    v = x.item() if hasattr(x, "item") else x
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v
