"""``mavframes batch``: many logs into one Parquet dataset (the work is :mod:`mavframes.fleet`).

Progress goes to stderr: a bar with logs done, errors, throughput and ETA on a terminal, one
line per log otherwise (so a log file or a pipe shows each log as it is committed).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from mavframes.cli.common import BadInput, ConfigOpt, WindSource, err, out, settings, user_errors
from mavframes.text import for_markup

EPILOG = (
    "Examples: mavframes batch logs/ --out fleet  |  mavframes batch 'logs/**/*.tlog' --out"
    " fleet --workers 2  |  mavframes batch /mnt/logs --out /mnt/fleet --scheduler"
    " tcp://10.0.0.5:8786"
)


class BatchProgress:
    """The progress of a batch on stderr (see the module docstring)."""

    def __init__(self) -> None:
        self.bar: Progress | None = None
        self.task = None
        self.t0 = time.perf_counter()

    def start(self, to_read: int, result) -> None:
        if result.known:
            err.print(f"{result.known} of {result.found} logs are in {result.dataset} already")
        if result.ignored:
            err.print(f"ignored {result.ignored} files that are not logs")
        if result.dashboard:
            err.print(f"Dask dashboard: {result.dashboard}")
        err.print(f"reading {to_read} logs")
        self.t0 = time.perf_counter()
        if err.is_terminal and to_read:
            self.bar = Progress(
                TextColumn("batch"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("logs, {task.fields[errors]} errors, {task.fields[rate]}"),
                TimeRemainingColumn(),
                console=err,
                transient=True,
            )
            self.task = self.bar.add_task("batch", total=to_read, errors=0, rate="")
            self.bar.start()

    def outcome(self, o, result) -> None:
        elapsed = max(time.perf_counter() - self.t0, 1e-9)
        n = result.done + result.skipped + result.errors
        rate = f"{n / elapsed:.2f} logs/s, {result.bytes_read / 1e6 / elapsed:.1f} MB/s"
        if o.status == "error":
            where = "" if o.path in o.reason else f" {o.path}:"
            err.print(f"[yellow]error[/]{for_markup(f'{where} {o.reason}')}")
        elif self.bar is None:
            what = (
                f"{o.vehicles} vehicle{'s' * (o.vehicles != 1)}, {o.rows} rows"
                if o.status == "done"
                else "in the dataset already"
            )
            err.print(f"{o.status} {for_markup(str(o.path))} ({o.log_id}): {what}")
        if self.bar is not None:
            self.bar.update(self.task, completed=n, errors=result.errors, rate=rate)

    def stop(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def batch(
    paths: Annotated[
        list[str],
        typer.Argument(
            help="Log files, folders (searched recursively) and glob patterns (quote them).",
            show_default=False,
        ),
    ],
    out_path: Annotated[
        Path,
        typer.Option(
            "--out", help="The dataset folder (created, or added to).", show_default=False
        ),
    ],
    workers: Annotated[
        int | None,
        typer.Option("--workers", help="Local worker processes (default: the cores)."),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            help="Run on this Dask scheduler, e.g. tcp://host:8786 (pip install"
            " 'mavframes\\[fleet]'); its workers must see the logs and --out at the same paths.",
        ),
    ] = None,
    retry_errors: Annotated[
        bool,
        typer.Option("--retry-errors", help="Read again the logs earlier runs could not read."),
    ] = False,
    config: ConfigOpt = None,
    wind_source: WindSource = None,
) -> None:
    """Read many logs into one dataset: rows/ (every export, Hive-partitioned Parquet),
    flights.parquet (one row per log and vehicle) and errors.parquet. Logs already in the
    dataset (same content) are not read again; an interrupted batch goes on where it stopped."""
    with user_errors():
        from mavframes.fleet import run_batch

        cfg = settings(config, wind_source)
        if workers is not None and workers < 1:
            raise BadInput("--workers must be at least 1")
        if workers is not None and scheduler is not None:
            raise BadInput("give --workers or --scheduler, not both")
        progress = BatchProgress()
        try:
            result = run_batch(
                paths, out_path, cfg, workers=workers, scheduler=scheduler,
                retry_errors=retry_errors, on_start=progress.start, on_outcome=progress.outcome,
            )  # fmt: skip
        except KeyboardInterrupt:  # SIGINT or SIGTERM: exit status 130 or 143 (cli.exits)
            progress.stop()
            err.print("interrupted: what was committed stays; run the same command to go on")
            raise
        finally:
            progress.stop()
        out.print(
            f"{result.dataset}: {result.done} logs read, {result.skipped + result.known} already"
            f" there, {result.errors} errors in {result.elapsed_s:.1f} s"
            f" ({result.bytes_read / 1e6:.0f} MB); flights.parquet {result.flights_rows} rows,"
            f" errors.parquet {result.errors_rows} rows"
        )
