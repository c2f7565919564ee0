"""``mavframes demo``: the simulator and the monitor together, recorded or live."""

from __future__ import annotations

import os
import socket
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

from mavframes.cli.common import (
    GRPC_PORT,
    WEB_PORT,
    Bind,
    ConfigOpt,
    Connect,
    GrpcPort,
    Overwrite,
    Serve,
    SimDuration,
    Sinks,
    Spawn,
    WebPort,
    WindFrom,
    WindSpeed,
    open_sinks,
    out,
    positive,
    print_written,
    progress_bar,
    say,
    settings,
    sim_config,
    skip_pandas_probe,
    user_errors,
)
from mavframes.config import Config

EPILOG = "Examples: mavframes demo  |  mavframes demo --spawn  |  mavframes demo --serve"

#: The demo's own recording, in the working folder (replaced by the next demo).
DEFAULT_RRD = "demo.rrd"


def _has_display() -> bool:
    from mavframes.sinks.rerun_open import has_display

    return has_display()


def demo(
    rrd: Annotated[Path | None, typer.Option("--rrd", help="Where to record.")] = None,
    spawn: Spawn = False,
    serve: Serve = False,
    bind: Bind = "127.0.0.1",
    grpc_port: GrpcPort = GRPC_PORT,
    web_port: WebPort = WEB_PORT,
    connect: Connect = None,
    duration: SimDuration = 300.0,
    wind_speed: WindSpeed = 8.0,
    wind_from: WindFrom = 300.0,
    speedup: Annotated[
        float, typer.Option("--speedup", help="Live demo: flight seconds per real second.")
    ] = 1.0,
    overwrite: Overwrite = False,
    config: ConfigOpt = None,
) -> None:
    """The simulator and the monitor together. By default writes demo.rrd (a 5-minute flight;
    the demo.rrd of an earlier demo is replaced, and it says so).

    With --spawn, --serve or --connect the simulated autopilot flies live over UDP on
    127.0.0.1 and the monitor streams the frames to the viewer as they come.
    """
    with user_errors():
        cfg = settings(config)
        sim_cfg = sim_config(duration, wind_speed, wind_from, 0.0, "tour", 1)
        # The default file is the demo's own: a rerun of the demo replaces it (and says so).
        # A file named with --rrd follows the rule of every output: --overwrite to replace it.
        default = Path.cwd() / DEFAULT_RRD
        fallback = rrd or default  # --spawn without a display records here
        sinks = Sinks(
            rrd, spawn, serve, bind, grpc_port, web_port, connect, fallback,
            overwrite=overwrite or rrd is None,
        )  # fmt: skip
        recorded = not (spawn or serve or connect)
        if recorded:
            sinks = Sinks(rrd=rrd or default, overwrite=sinks.overwrite)
        sinks.check()
        writes_default = rrd is None and (recorded or (spawn and not _has_display()))
        if writes_default and os.path.lexists(default):
            say(f"replacing the {DEFAULT_RRD} of an earlier demo")
        if recorded:
            _recorded(sim_cfg, cfg, sinks)
        else:
            positive(speedup, "--speedup")
            _live(sim_cfg, cfg, sinks, speedup)


def _recorded(sim_cfg, cfg: Config, sinks: Sinks) -> None:
    from mavframes import sim
    from mavframes.checks import check_vehicles
    from mavframes.pipeline import read_tlog
    from mavframes.report import summary
    from mavframes.sinks.record import record_flight

    skip_pandas_probe()  # nothing here hands pyarrow pandas objects
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "demo.tlog"
        with progress_bar() as bar:
            task = bar.add_task("simulating the demo flight", total=sim_cfg.duration_s)
            sim.write_tlog(
                path, config=sim_cfg, progress=lambda d, total: bar.update(task, completed=d)
            )
        flight = read_tlog(path, cfg)
    flags = check_vehicles(flight.vehicles, cfg.checks)
    opened = open_sinks(sinks)
    record_flight(opened, flight.vehicles, flags, cfg.view, flight.events)
    summary(
        out,
        flight.vehicles,
        flags,
        f"demo: {sim_cfg.duration_s:g} s tour, wind {sim_cfg.wind_speed_mps:g} m/s from"
        f" {sim_cfg.wind_from_deg:g} deg",
    )
    print_written(opened)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _live(sim_cfg, cfg: Config, sinks: Sinks, speedup: float) -> None:
    from mavframes import sim
    from mavframes.cli.live import link_config
    from mavframes.ingest.link.link import Link
    from mavframes.live import run_live
    from mavframes.report import summary

    port = _free_udp_port()
    opened = open_sinks(sinks, live=True)
    stop = threading.Event()
    result: dict[str, Any] = {}

    with Link(link_config(cfg, f"udpin:127.0.0.1:{port}")) as link:

        def fly() -> None:
            try:
                result["sim"] = sim.serve(
                    f"udpout:127.0.0.1:{port}", config=sim_cfg, speedup=speedup,
                    duration_s=sim_cfg.duration_s, stop_event=stop,
                )  # fmt: skip
            finally:
                link.close()  # the flight is over: end the monitor's loop

        def messages(_stop: threading.Event) -> Iterator[tuple[float, Any]]:
            pilot = threading.Thread(target=fly, daemon=True)
            pilot.start()
            try:
                yield from link.messages()
            finally:
                stop.set()
                pilot.join(timeout=5.0)

        session = run_live(
            opened, cfg, messages, keep_serving=sinks.serve, on_stop=stop.set,
            ready=f"flying {sim_cfg.duration_s / speedup:.0f} s; Ctrl-C to stop", say=say,
        )  # fmt: skip
    summary(out, session.tables(), session.flags(), "live demo")
    print_written(opened)
