"""The ``mavframes`` command line: thin typer commands over ingest -> derive -> sinks.

Every command exits 0 on success and 2 on bad input, with a one-line reason on stderr; long
work shows a progress bar with ETA on stderr and ends with a short summary.
"""

from __future__ import annotations

import dataclasses
import socket
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    Progress,
    TaskProgressColumn,
    TextColumn,
    TimeRemainingColumn,
)

from mavframes.config import WIND_SOURCE_CHOICES, Config, ConfigError, load_config

err = Console(stderr=True, highlight=False, soft_wrap=True)
out = Console(highlight=False, soft_wrap=True)

app = typer.Typer(
    name="mavframes",
    help="Coordinate frames of a fixed-wing UAV from its MAVLink telemetry (Beard & McLain ch. 2),"
    " in the Rerun viewer.",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode="rich",
    context_settings={"help_option_names": ["-h", "--help"]},
)


class BadInput(Exception):
    """Input the user can fix: reported in one line, exit status 2."""


def fail(message: str) -> NoReturn:
    err.print(f"[bold red]mavframes:[/] {message}", soft_wrap=True)
    raise typer.Exit(2)


@contextmanager
def user_errors() -> Iterator[None]:
    """Turn the project's known input errors into one line and exit status 2."""
    from mavframes.ingest.link_connection import ConnectionStringError
    from mavframes.ingest.sources import SourceError
    from mavframes.sinks.rerun_open import SinkError

    try:
        yield
    except (BadInput, ConfigError, SourceError, ConnectionStringError, SinkError) as e:
        fail(str(e))
    except FileNotFoundError as e:
        fail(f"no such file: {e.filename}")
    except IsADirectoryError as e:
        fail(f"is a directory, not a file: {e.filename}")
    except PermissionError as e:
        fail(f"permission denied: {e.filename}")


def progress_bar() -> Progress:
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TaskProgressColumn(),
        TimeRemainingColumn(),
        console=err,
        transient=True,
    )


# -- options shared by several commands ------------------------------------------------------

Rrd = Annotated[Path | None, typer.Option("--rrd", help="Record to this .rrd file (headless).")]
Spawn = Annotated[bool, typer.Option("--spawn", help="Start the Rerun viewer and stream to it.")]
Serve = Annotated[
    bool, typer.Option("--serve", help="Serve Rerun's gRPC server and web viewer (see --bind).")
]
Bind = Annotated[
    str, typer.Option("--bind", help="Address --serve listens on (0.0.0.0: the whole network).")
]
Connect = Annotated[
    str | None,
    typer.Option(
        "--connect", help="Stream to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy."
    ),
]
ConfigOpt = Annotated[
    Path | None,
    typer.Option("--config", help="Settings file (TOML); default configs/default.toml."),
]
WindSource = Annotated[
    str | None,
    typer.Option(
        "--wind-source",
        help="auto (the autopilot's WIND / WIND_COV, else the estimate), WIND, WIND_COV,"
        " estimate or none.",
    ),
]
Tlog = Annotated[Path, typer.Argument(help="A MAVLink telemetry log (.tlog).", show_default=False)]


def settings(config: Path | None, wind_source: str | None = None) -> Config:
    """The configuration file (or the defaults) with command-line overrides applied."""
    cfg = load_config(config)
    if wind_source is not None:
        if wind_source not in WIND_SOURCE_CHOICES:
            raise BadInput(
                f"--wind-source must be one of {', '.join(WIND_SOURCE_CHOICES)},"
                f" not {wind_source!r}"
            )
        cfg = dataclasses.replace(
            cfg, align=dataclasses.replace(cfg.align, wind_source=wind_source)
        )
    return cfg


def open_sinks(rrd: Path | None, spawn: bool, serve: bool, bind: str, connect: str | None):
    from mavframes.sinks.rerun_open import open_recording

    opened = open_recording(
        "mavframes", rrd_path=rrd, spawn=spawn, serve=serve, bind=bind, connect_url=connect,
        stderr=sys.stderr,
    )  # fmt: skip
    for what, where in (
        ("recording to", opened.rrd_path),
        ("web viewer at", opened.web_url),
        ("gRPC server at", opened.grpc_url if serve else None),
    ):
        if where:
            err.print(f"{what} {where}")
    return opened


def rerun_command() -> str:
    """How to start the viewer from here: ``rerun`` if on PATH, else the one beside Python."""
    import shutil

    beside = Path(sys.executable).parent / "rerun"
    found = shutil.which("rerun")
    if found and Path(found).resolve() == beside.resolve():
        return "rerun"
    return str(beside) if beside.exists() else "rerun"


def print_written(rrd: Path) -> None:
    out.print(f"wrote {rrd}\nopen it with:  {rerun_command()} {rrd}")


def check_tlog(path: Path) -> None:
    if not path.exists():
        raise BadInput(f"no such file: {path}")
    if path.is_dir():
        raise BadInput(f"{path} is a directory, not a .tlog")


def read_flight(tlog: Path, cfg: Config):
    """Decode, align and derive a log, with a progress bar on stderr."""
    from mavframes.pipeline import read_tlog

    check_tlog(tlog)
    with progress_bar() as bar:
        task = bar.add_task(f"reading {tlog.name}", total=max(tlog.stat().st_size, 1))
        return read_tlog(tlog, cfg, progress=lambda done, total: bar.update(task, completed=done))


def summarise(flight_vehicles, flags_by_vehicle=None, title: str | None = None) -> None:
    """A short table per vehicle on stdout: rows, time span, what could be derived."""
    import numpy as np

    from mavframes.tables import WIND_SOURCES

    if title:
        out.print(title)
    if not flight_vehicles:
        out.print("  no vehicle sent attitude messages: nothing to derive")
    for d in flight_vehicles:
        v, a = d.vehicle, d.aligned
        t = a.t_boot_s if np.isfinite(a.t_boot_s).all() else a.t_unix_s
        span = float(t[-1] - t[0]) if len(d) else 0.0
        out.print(
            f"  {v.key}: {v.type_name} / {v.autopilot_name}, {len(d)} attitude samples over"
            f" {span:.1f} s"
        )
        if not v.flies:
            out.print(f"    {v.type_name} does not fly: no air data (V_a, alpha, beta, gamma_a)")
        else:
            ok = np.isfinite(d.alpha)
            out.print(
                f"    alpha/beta defined on {100 * ok.mean():.0f}% of samples"
                + (f" (median V_a {np.nanmedian(d.airspeed[ok]):.1f} m/s)" if ok.any() else "")
            )
        counts = np.bincount(a.wind_source, minlength=len(WIND_SOURCES))
        used = ", ".join(
            f"{name} {100 * c / max(len(d), 1):.0f}%"
            for name, c in zip(WIND_SOURCES, counts, strict=True)
            if c
        )
        out.print(f"    wind source: {used}")
        for f in (flags_by_vehicle or {}).get(v.key, []):
            out.print(f"    [yellow]{f.kind}[/] {f.t_start_s:.1f}-{f.t_stop_s:.1f} s: {f.detail}")


# -- replay ----------------------------------------------------------------------------------


@app.command(epilog="Example: mavframes replay flight.tlog --rrd flight.rrd")
def replay(
    tlog: Tlog,
    rrd: Rrd = None,
    spawn: Spawn = False,
    serve: Serve = False,
    bind: Bind = "127.0.0.1",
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
        if speed is not None and not speed > 0:
            raise BadInput("--speed must be a positive number")
        if rrd is None and not (spawn or serve or connect):
            rrd = Path.cwd() / f"{tlog.stem}.rrd"
        if speed is not None:
            _replay_paced(tlog, cfg, speed, rrd, spawn, serve, bind, connect)
            return
        flight = read_flight(tlog, cfg)
        flags = _checks(flight.vehicles, cfg)
        from mavframes.sinks.rerun_columns import log_columns
        from mavframes.sinks.rerun_flags import log_flags
        from mavframes.sinks.rerun_open import StopOnSignals

        opened = open_sinks(rrd, spawn, serve, bind, connect)
        t0 = time.perf_counter()
        with StopOnSignals(opened) as guard:
            rows = log_columns(opened.rec, flight.vehicles, style=cfg.view)
            log_flags(opened.rec, flight.vehicles, flags)
            summarise(flight.vehicles, flags, f"{tlog.name}: {flight.source.summary()}")
            out.print(f"logged {rows} rows in {time.perf_counter() - t0:.1f} s")
            _serve_until_interrupted(guard, serve)
        if opened.rrd_path:
            print_written(opened.rrd_path)


def _checks(vehicles, cfg: Config):
    from mavframes.checks import check

    return {d.vehicle.key: check(d, cfg.checks) for d in vehicles}


def _serve_until_interrupted(guard, serve: bool) -> None:
    """With --serve, keep the server up (for viewers yet to connect) until Ctrl-C or SIGTERM."""
    if serve:
        err.print("serving; press Ctrl-C to stop")
        while not guard.stop.wait(0.5):
            pass


def _replay_paced(tlog, cfg, speed, rrd, spawn, serve, bind, connect) -> None:
    from mavframes.ingest.playback import paced_messages
    from mavframes.sinks.rerun_open import StopOnSignals

    opened = open_sinks(rrd, spawn, serve, bind, connect)
    session = LiveSession(opened, cfg)
    with StopOnSignals(opened, before_close=session.finish) as guard:
        for t, msg in paced_messages(tlog, cfg.link.dialect, speed, guard.stop):
            session.feed(t, msg)
        session.finish()
        _serve_until_interrupted(guard, serve)
    summarise(session.tables(), session.flags(), f"{tlog.name} at {speed:g}x")
    if opened.rrd_path:
        print_written(opened.rrd_path)


# -- live ------------------------------------------------------------------------------------


class LiveSession:
    """Live rows from messages into the live logger (and kept for the export and the summary)."""

    def __init__(self, opened, cfg: Config, keep_rows: bool = True) -> None:
        from mavframes.live import LiveMonitor
        from mavframes.pipeline import derive_config, enum_names
        from mavframes.sinks.rerun_live import LiveLogger

        self.cfg = cfg
        self.monitor = LiveMonitor(
            cfg, derive_config(cfg), enum_names(cfg.link.dialect), batch_s=cfg.align.live_batch_s
        )
        self.logger = LiveLogger(opened.rec, style=cfg.view, pace_s=cfg.view.live_delay_s)
        self.rows: list[Any] = []
        self.keep_rows = keep_rows
        self._finished = False
        self._tables = None

    def feed(self, t: float, msg: Any) -> None:
        for row in self.monitor.feed(t, msg):
            self.logger.log(row)
            if self.keep_rows:
                self.rows.append(row)
        self.logger.pump(t)

    def finish(self) -> None:
        if self._finished:
            return
        self._finished = True
        for row in self.monitor.flush():
            self.logger.log(row)
            if self.keep_rows:
                self.rows.append(row)
        self.logger.flush()

    def tables(self):
        from mavframes.live import collect

        if self._tables is None:
            self._tables = collect(self.rows) if self.rows else []
        return self._tables

    def flags(self):
        return _checks(self.tables(), self.cfg)


@app.command(
    epilog="Examples: mavframes live udpin:0.0.0.0:14550 --spawn  |  mavframes live"
    " tcp:127.0.0.1:5760 --rrd flight.rrd  |  mavframes live /dev/ttyUSB0 --baud 57600 --passive"
)
def live(
    connection: Annotated[
        str,
        typer.Argument(
            help="udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or a serial"
            " device.",
            show_default=False,
        ),
    ],
    rrd: Rrd = None,
    spawn: Spawn = False,
    serve: Serve = False,
    bind: Bind = "127.0.0.1",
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
        if export is not None and export.suffix.lower() not in (".parquet", ".csv"):
            raise BadInput(f"--export {export}: use a .parquet or .csv file name")
        if duration is not None and not duration > 0:
            raise BadInput("--duration must be a positive number of seconds")
        from mavframes.ingest.link import Link, LinkConfig
        from mavframes.sinks.rerun_open import StopOnSignals

        link_cfg = _link_config(cfg, connection, passive, baud)
        opened = open_sinks(rrd, spawn or not (rrd or serve or connect), serve, bind, connect)
        session = LiveSession(opened, cfg)
        with (
            Link(LinkConfig(**link_cfg)) as link,
            StopOnSignals(opened, before_close=session.finish) as guard,
        ):
            threading.Thread(target=lambda: (guard.stop.wait(), link.close()), daemon=True).start()
            err.print(f"listening on {connection}" + (" (passive)" if passive else ""))
            for t, msg in link.messages(duration_s=duration):
                session.feed(t, msg)
                if guard.stop.is_set():
                    break
            guard.stop.set()
        s = link.stats
        summarise(
            session.tables(),
            session.flags(),
            f"{connection}: {s.received} messages, {s.bad_frames} bad frames,"
            f" {s.reconnects} reconnects, {len(link.gaps)} gaps",
        )
        for g in link.gaps:
            out.print(f"  gap ({g.kind}): {g.reason}")
        if export is not None:
            _write_export(session.tables(), export)
        if opened.rrd_path:
            print_written(opened.rrd_path)


def _link_config(cfg: Config, connection: str, passive: bool, baud: int | None) -> dict:
    link = dataclasses.asdict(cfg.link)
    link.update(connection=connection, passive=passive or cfg.link.passive)
    if baud is not None:
        link["baud"] = baud
    return link


def _write_export(tables, path: Path) -> None:
    from mavframes.sinks.export import write_table

    table = write_table(tables, path)
    out.print(f"wrote {path}: {table.num_rows} rows, {table.num_columns} columns")


# -- export, info ----------------------------------------------------------------------------


@app.command(epilog="Example: mavframes export flight.tlog --out flight.parquet")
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
        if out_path.suffix.lower() not in (".parquet", ".csv"):
            raise BadInput(f"--out {out_path}: use a .parquet or .csv file name")
        cfg = settings(config, wind_source)
        flight = read_flight(tlog, cfg)
        flags = _checks(flight.vehicles, cfg)
        _write_export(flight.vehicles, out_path)
        summarise(flight.vehicles, flags, f"{tlog.name}: {flight.source.summary()}")


@app.command(epilog="Example: mavframes info flight.tlog")
def info(tlog: Tlog, config: ConfigOpt = None, wind_source: WindSource = None) -> None:
    """What a log holds: vehicles, duration, message rates, corrupt frames, what can be derived."""
    with user_errors():
        cfg = settings(config, wind_source)
        flight = read_flight(tlog, cfg)
        flags = _checks(flight.vehicles, cfg)
        from mavframes.report import report

        report(out, flight, flags)


# -- simulate, demo --------------------------------------------------------------------------


SimDuration = Annotated[float, typer.Option("--duration", help="Flight time [s].")]
WindSpeed = Annotated[float, typer.Option("--wind-speed", help="Wind speed [m/s].")]
WindFrom = Annotated[
    float, typer.Option("--wind-from", help="Direction the wind comes FROM [deg, 0 = north].")
]


def _sim_config(duration: float, wind_speed: float, wind_from: float, veer: float, plan: str,
                sysid: int):  # fmt: skip
    from mavframes.sim import SimConfig

    try:
        return SimConfig(
            duration_s=duration, wind_speed_mps=wind_speed, wind_from_deg=wind_from,
            wind_veer_deg_per_min=veer, plan=plan, sysid=sysid,
        )  # fmt: skip
    except ValueError as e:
        raise BadInput(str(e)) from None


@app.command(
    epilog="Examples: mavframes simulate --out udpout:127.0.0.1:14550  |  mavframes simulate"
    " --tlog sim.tlog --duration 600 --wind-speed 8 --wind-from 270  |  mavframes simulate"
    " --replay-logs replay_logs"
)
def simulate(
    out_conn: Annotated[
        str | None,
        typer.Option(
            "--out",
            help="Send live over this pymavlink connection (default udpout:127.0.0.1:14550"
            " unless only --tlog is given).",
        ),
    ] = None,
    tlog: Annotated[
        Path | None, typer.Option("--tlog", help="Write what is sent into this .tlog.")
    ] = None,
    duration: SimDuration = 300.0,
    wind_speed: WindSpeed = 5.0,
    wind_from: WindFrom = 270.0,
    veer: Annotated[
        float, typer.Option("--wind-veer", help="Wind veer rate [deg/min] (clockwise +).")
    ] = 0.0,
    speedup: Annotated[
        float, typer.Option("--speedup", help="Flight seconds per real second (live only).")
    ] = 1.0,
    plan: Annotated[str, typer.Option("--plan", help="tour, straight or orbits.")] = "tour",
    sysid: Annotated[int, typer.Option("--sysid", help="MAVLink system id.")] = 1,
    replay_logs: Annotated[
        Path | None,
        typer.Option(
            "--replay-logs", help="Write the small demo logs (calm, crosswind, turns) here."
        ),
    ] = None,
    extra_streams: Annotated[
        bool | None,
        typer.Option(
            "--extra-streams/--no-extra-streams",
            help="Also send ArduPlane's other messages (SYS_STATUS, RAW_IMU, ...). Default: on for"
            " --tlog alone, off on a live link.",
        ),
    ] = None,
) -> None:
    """The built-in simulated fixed-wing autopilot: ArduPlane-like MAVLink 2, no hardware."""
    with user_errors():
        from mavframes import sim

        if replay_logs is not None:
            results = sim.write_replay_logs(replay_logs)
            for name, r in results.items():
                out.print(f"wrote {r.path}: {r.frames} frames, {r.bytes / 1e6:.2f} MB ({name})")
            return
        cfg = _sim_config(duration, wind_speed, wind_from, veer, plan, sysid)
        if out_conn is None and tlog is not None:
            with progress_bar() as bar:
                task = bar.add_task(f"simulating {duration:g} s", total=duration)
                r = sim.write_tlog(
                    tlog,
                    config=cfg,
                    extra_streams=True if extra_streams is None else extra_streams,
                    progress=lambda done, total: bar.update(task, completed=done),
                )
            out.print(f"wrote {r.path}: {r.frames} frames, {r.bytes / 1e6:.1f} MB")
            return
        if not speedup > 0:
            raise BadInput("--speedup must be a positive number")
        conn = out_conn or sim.DEFAULT_CONNECTION
        from mavframes.ingest.link_connection import parse_connection

        parse_connection(conn)  # a clear error for a malformed string
        err.print(f"simulated autopilot on {conn} ({speedup:g}x); Ctrl-C to stop")
        r = sim.serve(
            conn, config=cfg, speedup=speedup, duration_s=duration, tlog=tlog,
            extra_streams=bool(extra_streams),
        )  # fmt: skip
        out.print(
            f"sent {sum(r.sent.values())} messages over {r.flight_time_s:.1f} s of flight"
            f" ({r.stopped_by}); ground-station heartbeats received: {r.gcs_heartbeats}"
        )


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@app.command(
    epilog="Examples: mavframes demo  |  mavframes demo --spawn  |  mavframes demo --serve"
)
def demo(
    rrd: Annotated[Path | None, typer.Option("--rrd", help="Where to record.")] = None,
    spawn: Spawn = False,
    serve: Serve = False,
    bind: Bind = "127.0.0.1",
    connect: Connect = None,
    duration: SimDuration = 300.0,
    wind_speed: WindSpeed = 8.0,
    wind_from: WindFrom = 300.0,
    speedup: Annotated[
        float, typer.Option("--speedup", help="Live demo: flight seconds per real second.")
    ] = 1.0,
    config: ConfigOpt = None,
) -> None:
    """The simulator and the monitor together. By default writes demo.rrd (a 5-minute flight).

    With --spawn, --serve or --connect the simulated autopilot flies live over UDP on
    127.0.0.1 and the monitor streams the frames to the viewer as they come.
    """
    with user_errors():
        cfg = settings(config)
        sim_cfg = _sim_config(duration, wind_speed, wind_from, 0.0, "tour", 1)
        if not (spawn or serve or connect):
            _demo_recorded(sim_cfg, cfg, rrd or Path.cwd() / "demo.rrd")
        else:
            if not speedup > 0:
                raise BadInput("--speedup must be a positive number")
            _demo_live(sim_cfg, cfg, rrd, spawn, serve, bind, connect, speedup)


def _demo_recorded(sim_cfg, cfg: Config, rrd: Path) -> None:
    from mavframes import sim
    from mavframes.pipeline import read_tlog
    from mavframes.sinks.rerun_columns import log_columns
    from mavframes.sinks.rerun_flags import log_flags
    from mavframes.sinks.rerun_open import StopOnSignals

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "demo.tlog"
        with progress_bar() as bar:
            task = bar.add_task("simulating the demo flight", total=sim_cfg.duration_s)
            sim.write_tlog(
                path, config=sim_cfg, progress=lambda d, total: bar.update(task, completed=d)
            )
        flight = read_tlog(path, cfg)
    flags = _checks(flight.vehicles, cfg)
    opened = open_sinks(rrd, False, False, "127.0.0.1", None)
    with StopOnSignals(opened):
        log_columns(opened.rec, flight.vehicles, style=cfg.view)
        log_flags(opened.rec, flight.vehicles, flags)
    summarise(
        flight.vehicles,
        flags,
        f"demo: {sim_cfg.duration_s:g} s tour, wind {sim_cfg.wind_speed_mps:g} m/s from"
        f" {sim_cfg.wind_from_deg:g} deg",
    )
    print_written(rrd)


def _demo_live(sim_cfg, cfg, rrd, spawn, serve, bind, connect, speedup) -> None:
    from mavframes import sim
    from mavframes.ingest.link import Link, LinkConfig
    from mavframes.sinks.rerun_open import StopOnSignals

    port = _free_udp_port()
    opened = open_sinks(rrd, spawn, serve, bind, connect)
    session = LiveSession(opened, cfg)
    stop = threading.Event()
    result: dict[str, Any] = {}

    link_cfg = _link_config(cfg, f"udpin:127.0.0.1:{port}", False, None)
    with (
        Link(LinkConfig(**link_cfg)) as link,
        StopOnSignals(opened, before_close=session.finish) as guard,
    ):

        def fly() -> None:
            try:
                result["sim"] = sim.serve(
                    f"udpout:127.0.0.1:{port}", config=sim_cfg, speedup=speedup,
                    duration_s=sim_cfg.duration_s, stop_event=stop,
                )  # fmt: skip
            finally:
                link.close()  # the flight is over: end the monitor's loop

        pilot = threading.Thread(target=fly, daemon=True)
        pilot.start()
        threading.Thread(target=lambda: (guard.stop.wait(), stop.set()), daemon=True).start()
        err.print(f"flying {sim_cfg.duration_s / speedup:.0f} s; Ctrl-C to stop")
        for t, msg in link.messages():
            session.feed(t, msg)
        stop.set()
        pilot.join(timeout=5.0)
        session.finish()
        _serve_until_interrupted(guard, serve)
    summarise(session.tables(), session.flags(), "live demo")
    if opened.rrd_path:
        print_written(opened.rrd_path)


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point."""
    app(args=argv, prog_name="mavframes")
