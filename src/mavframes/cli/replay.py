"""``mavframes replay``: a log into the Rerun scene, whole (columns) or paced (the live path)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mavframes.cli.common import (
    GRPC_PORT,
    WEB_PORT,
    Bind,
    ConfigOpt,
    Connect,
    GrpcPort,
    Rrd,
    Serve,
    Sinks,
    Spawn,
    Tlog,
    WebPort,
    WindSource,
    check_tlog,
    open_sinks,
    out,
    positive,
    print_written,
    read_flight,
    say,
    settings,
    user_errors,
)

EPILOG = "Example: mavframes replay flight.tlog --rrd flight.rrd"


def replay(
    tlog: Tlog,
    rrd: Rrd = None,
    spawn: Spawn = False,
    serve: Serve = False,
    bind: Bind = "127.0.0.1",
    grpc_port: GrpcPort = GRPC_PORT,
    web_port: WebPort = WEB_PORT,
    connect: Connect = None,
    speed: Annotated[
        float | None,
        typer.Option(
            "--speed",
            help="Pace the log in real time times this (1: like a live link). Default: as fast"
            " as possible.",
        ),
    ] = None,
    config: ConfigOpt = None,
    wind_source: WindSource = None,
) -> None:
    """Replay a .tlog into the Rerun scene. With no sink named, writes <tlog name>.rrd here."""
    with user_errors():
        cfg = settings(config, wind_source)
        check_tlog(tlog)
        positive(speed, "--speed")
        sinks = Sinks(rrd, spawn, serve, bind, grpc_port, web_port, connect)
        if not sinks.any:
            sinks = Sinks(rrd=Path.cwd() / f"{tlog.stem}.rrd")
        if speed is not None:
            _paced(tlog, cfg, speed, sinks)
        else:
            _whole(tlog, cfg, sinks)


def _whole(tlog: Path, cfg, sinks: Sinks) -> None:
    import time

    from mavframes.checks import check_vehicles
    from mavframes.report import summary
    from mavframes.sinks.record import record_flight

    flight = read_flight(tlog, cfg)
    flags = check_vehicles(flight.vehicles, cfg.checks)
    opened = open_sinks(sinks)
    t0 = time.perf_counter()

    def logged(rows: int) -> None:
        summary(out, flight.vehicles, flags, f"{tlog.name}: {flight.source.summary()}")
        out.print(f"logged {rows} rows in {time.perf_counter() - t0:.1f} s")

    record_flight(
        opened, flight.vehicles, flags, cfg.view, flight.events, keep_serving=sinks.serve,
        on_logged=logged, say=say,
    )  # fmt: skip
    print_written(opened)


def _paced(tlog: Path, cfg, speed: float, sinks: Sinks) -> None:
    from mavframes.ingest.playback import paced_messages
    from mavframes.live import run_live
    from mavframes.report import summary

    opened = open_sinks(sinks)
    session = run_live(
        opened, cfg, lambda stop: paced_messages(tlog, cfg.link.dialect, speed, stop),
        keep_serving=sinks.serve, say=say,
    )  # fmt: skip
    summary(out, session.tables(), session.flags(), f"{tlog.name} at {speed:g}x")
    print_written(opened)
