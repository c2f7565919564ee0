"""``mavframes info``: what a log holds and what can be derived from it."""

from __future__ import annotations

from mavframes.cli.common import (
    ConfigOpt,
    Tlog,
    WindSource,
    out,
    read_flight,
    settings,
    user_errors,
)

EPILOG = "Example: mavframes info flight.tlog"


def info(tlog: Tlog, config: ConfigOpt = None, wind_source: WindSource = None) -> None:
    """What a log holds: vehicles, duration, message rates, corrupt frames, what can be derived."""
    with user_errors():
        cfg = settings(config, wind_source)
        flight = read_flight(tlog, cfg)
        from mavframes.checks import check_vehicles
        from mavframes.report import report

        report(out, flight, check_vehicles(flight.vehicles, cfg.checks))
