"""``mavframes live``: monitor a MAVLink link like a ground station."""

from __future__ import annotations

import dataclasses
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
    WebPort,
    WindSource,
    check_table_path,
    open_sinks,
    out,
    override,
    positive,
    print_written,
    say,
    settings,
    user_errors,
    write_export,
)
from mavframes.config import Config

EPILOG = (
    "Examples: mavframes live udpin:0.0.0.0:14550 --spawn  |  mavframes live"
    " tcp:127.0.0.1:5760 --rrd flight.rrd  |  mavframes live /dev/ttyUSB0 --baud 57600 --passive"
)


def live(
    connection: Annotated[
        str | None,
        typer.Argument(
            help="udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or a serial"
            " device. Default: [link] connection of the settings (udpin:0.0.0.0:14550).",
            show_default=False,
        ),
    ] = None,
    rrd: Rrd = None,
    spawn: Spawn = False,
    serve: Serve = False,
    bind: Bind = "127.0.0.1",
    grpc_port: GrpcPort = GRPC_PORT,
    web_port: WebPort = WEB_PORT,
    connect: Connect = None,
    passive: Annotated[
        bool, typer.Option("--passive", help="Send nothing: listen beside another ground station.")
    ] = False,
    duration: Annotated[
        float | None, typer.Option("--duration", help="Stop after this many seconds.")
    ] = None,
    baud: Annotated[int | None, typer.Option("--baud", help="Serial baud rate.")] = None,
    export: Annotated[
        Path | None,
        typer.Option(
            "--export", help="Also write the derived table (.parquet or .csv) at the end."
        ),
    ] = None,
    config: ConfigOpt = None,
    wind_source: WindSource = None,
) -> None:
    """Monitor a live MAVLink link: heartbeats and stream requests like a ground station."""
    with user_errors():
        cfg = settings(config, wind_source)
        if export is not None:
            check_table_path(export, "--export")
        positive(duration, "--duration", "number of seconds")
        from mavframes.ingest.link import Link
        from mavframes.live import run_live
        from mavframes.report import summary

        link_cfg = link_config(cfg, connection, passive, baud)
        connection = link_cfg.connection
        sinks = Sinks(rrd, spawn, serve, bind, grpc_port, web_port, connect)
        opened = open_sinks(sinks if sinks.any else dataclasses.replace(sinks, spawn=True))
        with Link(link_cfg) as link:
            session = run_live(
                opened, cfg, lambda stop: link.messages(duration_s=duration), on_stop=link.close,
                ready=f"listening on {connection}" + (" (passive)" if passive else ""), say=say,
            )  # fmt: skip
        s = link.stats
        summary(
            out,
            session.tables(),
            session.flags(),
            f"{connection}: {s.received} messages, {s.bad_frames} bad frames,"
            f" {s.reconnects} reconnects, {len(link.gaps)} gaps",
        )
        for g in link.gaps:
            out.print(f"  gap ({g.kind}): {g.reason}")
        if export is not None:
            write_export(session.tables(), export)
        print_written(opened)


def link_config(
    cfg: Config, connection: str | None, passive: bool = False, baud: int | None = None
):
    """The link's settings: the ``[link]`` section with the command line's overrides."""
    link = cfg.link
    if connection is not None:
        link = override(link, "connection", connection)
    if passive:
        link = override(link, "--passive", True)
    if baud is not None:
        link = override(link, "--baud", baud)
    return link
