"""``mavframes export``: the derived table of a log as Parquet or CSV."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mavframes.cli.common import (
    ConfigOpt,
    Tlog,
    WindSource,
    check_table_path,
    out,
    read_flight,
    settings,
    user_errors,
    write_export,
)

EPILOG = "Example: mavframes export flight.tlog --out flight.parquet"


def export(
    tlog: Tlog,
    out_path: Annotated[
        Path,
        typer.Option("--out", help="FILE.parquet or FILE.csv", show_default=False),
    ],
    config: ConfigOpt = None,
    wind_source: WindSource = None,
) -> None:
    """Write the derived table: one row per attitude sample per vehicle (degrees, m/s)."""
    with user_errors():
        check_table_path(out_path, "--out")
        cfg = settings(config, wind_source)
        flight = read_flight(tlog, cfg)
        from mavframes.calibration import vehicle_params
        from mavframes.checks import check_vehicles
        from mavframes.report import summary

        flags = check_vehicles(flight.vehicles, cfg.checks)
        write_export(flight.vehicles, out_path)
        summary(
            out,
            flight.vehicles,
            flags,
            f"{tlog.name}: {flight.source.summary()}",
            params=vehicle_params(flight.messages),
        )
