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
    SimDuration,
    Sinks,
    WindFrom,
    WindSpeed,
    open_sinks,
    out,
    positive,
    print_written,
    progress_bar,
    say,
    sim_config,
    skip_pandas_probe,
    user_errors,
)
from mavframes.cli.shared_options import RunOptions, SinkOptions, shared_options
from mavframes.config import Config

EPILOG = "Examples: mavframes demo  |  mavframes demo --spawn  |  mavframes demo --serve"

#: The demo's own recording, in the working folder (replaced by the next demo).
DEFAULT_RRD = "demo.rrd"


def _has_display() -> bool:
    from mavframes.sinks.rerun_open import has_display

    return has_display()


@shared_options
def demo(
    rrd: Annotated[Path | None, typer.Option("--rrd", help="Where to record.")] = None,
    *,
    recording: SinkOptions,
    duration: SimDuration = 300.0,
    wind_speed: WindSpeed = 8.0,
    wind_from: WindFrom = 300.0,
    speedup: Annotated[
        float,
        typer.Option("--speedup", help="Live demo: flight seconds per real second.", min=0.01),
    ] = 1.0,
    run: RunOptions,
) -> None:
    """The simulator and the monitor together. By default writes demo.rrd (a 5-minute flight;
    the demo.rrd of an earlier demo is replaced, and it says so).

    With --spawn, --serve or --connect the simulated autopilot flies live over UDP on
    127.0.0.1 and the monitor streams the frames to the viewer as they come.
    """
    with user_errors():
        cfg = run.settings()
        sim_cfg = sim_config(duration, wind_speed, wind_from, 0.0, "tour", 1)
        # The default file is the demo's own: a rerun of the demo replaces it (and says so).
        # A file named with --rrd follows the rule of every output: --overwrite to replace it.
        default = Path.cwd() / DEFAULT_RRD
        fallback = rrd or default  # --spawn without a display records here
        sinks = recording.sinks(spawn_fallback=fallback, overwrite=run.overwrite or rrd is None)
        recorded = not (recording.spawn or recording.serve or recording.connect)
        if recorded:
            sinks = Sinks(rrd=rrd or default, overwrite=sinks.overwrite)
        sinks.check()
        writes_default = rrd is None and (recorded or (recording.spawn and not _has_display()))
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
    from mavframes.pipeline import read_log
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
        flight = read_log(path, cfg)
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


def _live(sim_cfg, cfg: Config, sinks: Sinks, speedup: float) -> None:
    from mavframes import sim
    from mavframes.cli.live import link_config
    from mavframes.ingest.link.link import Link
    from mavframes.live import run_live
    from mavframes.report import summary

    # The monitor's socket, bound to a port the system picks and held from here on: the link
    # listens on it (and closes it), the simulator sends to its port.
    listening = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listening.bind(("127.0.0.1", 0))
    port = listening.getsockname()[1]
    link = Link(link_config(cfg, f"udpin:127.0.0.1:{port}"), bound=listening)
    try:
        opened = open_sinks(sinks, live=True)
    except BaseException:
        link.close()
        raise
    stop = threading.Event()
    result: dict[str, Any] = {}

    with link:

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
