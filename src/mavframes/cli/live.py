"""``mavframes live``: monitor a MAVLink link like a ground station."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated

import typer

from mavframes.cli.common import (
    BadInput,
    check_table_path,
    finish_export,
    open_sinks,
    out,
    override,
    positive,
    print_written,
    say,
    user_errors,
)
from mavframes.cli.shared_options import RunOptions, SinkOptions, shared_options
from mavframes.config import Config
from mavframes.ingest.vehicles import MAX_VEHICLES

EPILOG = (
    "Examples: mavframes live udpin:0.0.0.0:14550 --spawn  |  mavframes live"
    " tcp:127.0.0.1:5760 --rrd flight.rrd  |  mavframes live /dev/ttyUSB0 --baud 57600 --passive"
)


@shared_options
def live(
    connection: Annotated[
        str | None,
        typer.Argument(
            help="udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or a serial"
            " device. Default: [link] connection of the settings (udpin:0.0.0.0:14550).",
            show_default=False,
        ),
    ] = None,
    *,
    recording: SinkOptions,
    passive: Annotated[
        bool, typer.Option("--passive", help="Send nothing: listen beside another ground station.")
    ] = False,
    duration: Annotated[
        float | None, typer.Option("--duration", help="Stop after this long [s].", min=0.0)
    ] = None,
    baud: Annotated[int | None, typer.Option("--baud", help="Serial baud rate.", min=1)] = None,
    export: Annotated[
        Path | None,
        typer.Option(
            "--export",
            help="Also write the derived table (.parquet or .csv), streamed to disk as it goes.",
        ),
    ] = None,
    run: RunOptions,
    signing_key: Annotated[
        str | None,
        typer.Option(
            "--signing-key",
            help="MAVLink 2 signing: a passphrase (hashed with SHA-256, as MAVProxy's `signing"
            " setup`), 64 hex digits, or @FILE. Verifies what arrives, signs what is sent.",
            show_default=False,
        ),
    ] = None,
    require_signing: Annotated[
        bool,
        typer.Option("--require-signing", help="Drop (and count) unsigned frames too."),
    ] = False,
    max_vehicles: Annotated[
        int,
        typer.Option(
            "--max-vehicles",
            help="Vehicles shown at once; others are counted and ignored.",
            min=1,
        ),
    ] = MAX_VEHICLES,
) -> None:
    """Monitor a live MAVLink link: heartbeats and stream requests like a ground station."""
    with user_errors():
        cfg = run.settings()
        sinks = recording.sinks(overwrite=run.overwrite)
        sinks.check()
        if export is not None:
            check_table_path(export, "--export", run.overwrite)
        positive(duration, "--duration", "number of seconds")
        if max_vehicles < 1:
            raise BadInput("--max-vehicles must be at least 1")
        from mavframes.ingest.link.link import Link
        from mavframes.ingest.link.signing import signing_key as read_key
        from mavframes.live import LiveSession, run_live
        from mavframes.live.link_status import LinkStatus
        from mavframes.report import summary

        key = read_key(signing_key) if signing_key is not None else None
        if require_signing and key is None:
            raise BadInput("--require-signing needs --signing-key")
        link_cfg = dataclasses.replace(
            link_config(cfg, connection, passive, baud, key, require_signing),
            max_targets=max_vehicles,  # stream requests only for vehicles that can be shown
        )
        connection = link_cfg.connection
        link = Link(link_cfg)
        try:
            link.open(strict=True)  # a link that cannot work fails before any output is opened
        except BaseException:
            link.close()
            raise
        with link:
            opened = open_sinks(
                sinks if sinks.any else dataclasses.replace(sinks, spawn=True), live=True
            )
            if link.stats.rcvbuf_bytes:
                say(f"UDP receive buffer: {link.stats.rcvbuf_bytes / 1e6:.1f} MB granted")
            session = LiveSession(opened, cfg, say=say, max_vehicles=max_vehicles, export=export)
            status = LinkStatus(link, session, opened.rec, say=say)
            session = run_live(
                opened, cfg, lambda stop: status.watch(link.messages(duration_s=duration)),
                on_stop=link.close, session=session,
                ready=f"listening on {connection}" + (" (passive)" if passive else ""), say=say,
            )  # fmt: skip
        s = link.refresh_stats()
        summary(
            out,
            session.tables(),
            session.flags(),
            f"{connection}: {s.summary()}, {s.reconnects} reconnects, {len(link.gaps)} gaps"
            + status.vehicles_text(),
            why_no_rows=session.monitor.why_no_rows(),
        )
        for g in link.gaps:
            out.print(f"  gap ({g.kind}): {g.reason}")
        lat, mon = session.logger.latency, session.monitor
        if lat.n:
            out.print(
                f"  rows logged after arrival: p50 {lat.quantile(0.5) * 1e3:.0f} ms,"
                f" p95 {lat.quantile(0.95) * 1e3:.0f} ms, p99 {lat.quantile(0.99) * 1e3:.0f} ms"
                f" ({lat.n} rows, live_delay_s {cfg.view.live_delay_s:g})"
            )
        if mon.unbracketed:
            out.print(
                f"  {mon.unbracketed} rows not bracketed by their velocity in time: the latest"
                f" held, up to {mon.unbracketed_age_max_s * 1e3:.0f} ms old"
            )
        if export is not None:
            finish_export(session, export, metadata=status.metadata())
        print_written(opened)


def link_config(
    cfg: Config,
    connection: str | None,
    passive: bool = False,
    baud: int | None = None,
    signing_key: bytes | None = None,
    require_signing: bool = False,
):
    """The link's settings: the ``[link]`` section with the command line's overrides."""
    link = cfg.link
    if connection is not None:
        link = override(link, "connection", connection)
    if passive:
        link = override(link, "--passive", True)
    if baud is not None:
        link = override(link, "--baud", baud)
    if signing_key is not None or require_signing:
        try:
            link = dataclasses.replace(
                link, signing_key=signing_key, require_signing=require_signing
            )
        except ValueError as e:
            raise BadInput(str(e)) from None
    return link
