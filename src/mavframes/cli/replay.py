"""``mavframes replay``: a log into the Rerun scene, whole (columns) or paced (the live path)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mavframes.cli.common import (
    BadInput,
    End,
    Logs,
    Sinks,
    Start,
    check_logs,
    check_table_path,
    finish_export,
    open_sinks,
    out,
    positive,
    print_written,
    read_flight,
    say,
    skip_pandas_probe,
    user_errors,
    write_export,
)
from mavframes.cli.exits import Interrupted
from mavframes.cli.shared_options import RunOptions, SinkOptions, shared_options

EPILOG = (
    "Examples: mavframes replay flight.tlog --rrd flight.rrd;"
    " mavframes replay a.tlog b.bin --start 60 --end 300 (one subtree per log)"
)


@shared_options
def replay(
    logs: Logs,
    *,
    recording: SinkOptions,
    speed: Annotated[
        float | None,
        typer.Option(
            "--speed",
            help="Pace the log in real time times this (1: like a live link). Default: as fast"
            " as possible.",
            min=0.0,
        ),
    ] = None,
    start: Start = None,
    end: End = None,
    export: Annotated[
        Path | None,
        typer.Option(
            "--export",
            help="Also write the derived table (.parquet or .csv) from the same read of the log.",
        ),
    ] = None,
    run: RunOptions,
) -> None:
    """Replay logs into the Rerun scene (several: one subtree each). With no sink named, writes
    <log name>.rrd here (several logs: flights.rrd)."""
    with user_errors():
        positive(speed, "--speed")
        cfg = run.settings()
        check_logs(logs)
        name = f"{logs[0].stem}.rrd" if len(logs) == 1 else "flights.rrd"
        # Without a display --spawn records to <log name>.rrd here, as with no sink at all.
        sinks = recording.sinks(spawn_fallback=Path.cwd() / name, overwrite=run.overwrite)
        if not sinks.any:
            sinks = Sinks(rrd=Path.cwd() / name, overwrite=run.overwrite)
            sinks.check("the recording")
        else:
            sinks.check()
        if export is not None:
            if len(logs) > 1:
                raise BadInput(
                    "--export writes one log's table: use `mavframes export` for several"
                )
            check_table_path(export, "--export", run.overwrite)
        if speed is not None:
            if len(logs) > 1:
                raise BadInput("--speed plays one log at a time")
            _paced(logs[0], cfg, speed, sinks, start, end, export)
        else:
            _whole(logs, cfg, sinks, start, end, export)


def _whole(logs: list[Path], cfg, sinks: Sinks, start, end, export: Path | None) -> None:
    from mavframes.checks import check_vehicles

    skip_pandas_probe()  # nothing here hands pyarrow pandas objects
    flights = [read_flight(log, cfg, start, end) for log in logs]
    flags = [check_vehicles(f.vehicles, cfg.checks) for f in flights]
    opened = open_sinks(sinks)
    try:
        _record(logs, flights, flags, cfg, opened, sinks)
    except BaseException:  # a signal (or an error) before the recording's own guard closed it
        opened.close()
        raise
    if export is not None:  # the tables just recorded: the log is read once
        write_export(flights[0].vehicles, export, flights[0].modes())
    print_written(opened)  # after the export: a failed .rrd file does not lose it


def _record(logs: list[Path], flights, flags, cfg, opened, sinks: Sinks) -> None:
    """Record the flights read; a signal while logging ends the command (exit status 130 or
    143) with the recording closed, holding what was logged before it."""
    import time

    from mavframes.calibration import vehicle_params
    from mavframes.report import summary
    from mavframes.sinks.record import record_flight, record_flights

    t0 = time.perf_counter()

    def logged(rows: int) -> None:
        for log, flight, fl in zip(logs, flights, flags, strict=True):
            summary(
                out,
                flight.vehicles,
                fl,
                f"{log.name}: {flight.source.summary()}",
                params=vehicle_params(flight.messages),
            )
        out.print(f"logged {rows} rows in {time.perf_counter() - t0:.1f} s")

    if len(flights) == 1:
        record_flight(
            opened, flights[0].vehicles, flags[0], cfg.view, flights[0].events,
            keep_serving=sinks.serve, on_logged=logged, say=say, interruptible=True,
        )  # fmt: skip
    else:
        named = [
            (log.name, f.vehicles, fl) for log, f, fl in zip(logs, flights, flags, strict=True)
        ]
        record_flights(
            opened, named, cfg.view, [f.events for f in flights], keep_serving=sinks.serve,
            on_logged=logged, say=say, interruptible=True,
        )  # fmt: skip


def _paced(tlog: Path, cfg, speed: float, sinks: Sinks, start, end, export: Path | None) -> None:
    from mavframes.ingest.logs.playback import paced_messages
    from mavframes.ingest.logs.sources import format_of
    from mavframes.live import LiveSession, run_live
    from mavframes.report import summary

    if format_of(tlog).name != "tlog":
        raise BadInput(f"--speed plays telemetry logs (.tlog), not {format_of(tlog).description}")
    opened = open_sinks(sinks, live=True)
    session = run_live(
        opened, cfg,
        lambda stop: paced_messages(tlog, cfg.link.dialect, speed, stop, start_s=start, end_s=end),
        keep_serving=sinks.serve, say=say, session=LiveSession(opened, cfg, say=say, export=export),
    )  # fmt: skip
    summary(out, session.tables(), session.flags(), f"{tlog.name} at {speed:g}x")
    if session.signum is not None:  # stopped before the log's end: the recording is closed
        if session.export is not None:
            session.export.close()  # a partial table is never written
        print_written(opened)
        raise Interrupted(session.signum)
    if export is not None:
        finish_export(session, export)
    print_written(opened)  # after the export: a failed .rrd file does not lose it
