"""``mavframes export``: the derived table of each log as Parquet or CSV."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mavframes.cli.common import (
    BadInput,
    ConfigOpt,
    End,
    Logs,
    Overwrite,
    Start,
    WindSource,
    check_logs,
    check_output,
    check_table_path,
    out,
    read_flight,
    settings,
    user_errors,
    write_export,
)

EPILOG = (
    "Examples: mavframes export flight.tlog --out flight.parquet;"
    " mavframes export a.tlog b.bin c.ulg --out tables/ (one table per log: tables/a.tlog.parquet,"
    " ...)"
)

TableFormat = Annotated[
    str,
    typer.Option("--format", help="With several logs: the tables' format, parquet or csv."),
]


def export(
    logs: Logs,
    out_path: Annotated[
        Path,
        typer.Option(
            "--out",
            help="FILE.parquet or FILE.csv; with several logs a folder (one table per log, named"
            " after it).",
            show_default=False,
        ),
    ],
    start: Start = None,
    end: End = None,
    table_format: TableFormat = "parquet",
    overwrite: Overwrite = False,
    config: ConfigOpt = None,
    wind_source: WindSource = None,
) -> None:
    """Write the derived table: one row per attitude sample per vehicle (degrees, m/s, mode)."""
    with user_errors():
        check_logs(logs)
        if table_format not in ("parquet", "csv"):
            raise BadInput(f"--format must be parquet or csv, not {table_format!r}")
        if len(logs) == 1 and out_path.suffix:
            check_table_path(out_path, "--out", overwrite)
            targets = [out_path]
        else:
            if out_path.exists() and not out_path.is_dir():
                raise BadInput(f"--out {out_path}: with several logs, --out is a folder")
            targets = [out_path / f"{log.name}.{table_format}" for log in logs]
            for target in targets:  # every table checked before the first is written
                check_output(target, "--out", overwrite)
            out_path.mkdir(parents=True, exist_ok=True)
        cfg = settings(config, wind_source)
        from mavframes.calibration import vehicle_params
        from mavframes.checks import check_vehicles
        from mavframes.report import summary

        for log, target in zip(logs, targets, strict=True):
            flight = read_flight(log, cfg, start, end)
            flags = check_vehicles(flight.vehicles, cfg.checks)
            write_export(flight.vehicles, target, flight.modes())
            summary(
                out,
                flight.vehicles,
                flags,
                f"{log.name}: {flight.source.summary()}",
                params=vehicle_params(flight.messages),
            )
