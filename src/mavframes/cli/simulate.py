"""``mavframes simulate``: the built-in simulated autopilot, live or into a ``.tlog``."""

from __future__ import annotations

import enum
from pathlib import Path
from typing import Annotated

import typer

from mavframes.cli.common import (
    Overwrite,
    SimDuration,
    WindFrom,
    WindSpeed,
    out,
    positive,
    progress_bar,
    replace_outputs,
    say,
    sim_config,
    user_errors,
)
from mavframes.sim.plan import PLANS

#: The ``--plan`` choices (:data:`mavframes.sim.plan.PLANS`), so that help lists them.
PlanChoice = enum.Enum("PlanChoice", {p: p for p in PLANS}, type=str)  # type: ignore[misc]
DEFAULT_PLAN = PlanChoice("tour")

EPILOG = (
    "Examples: mavframes simulate --out udpout:127.0.0.1:14550  |  mavframes simulate"
    " --tlog sim.tlog --duration 600 --wind-speed 8 --wind-from 270  |  mavframes simulate"
    " --replay-logs replay_logs  |  mavframes simulate --tlog sim.tlog --ulog sim.ulg --bin sim.bin"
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
    ulog: Annotated[
        Path | None,
        typer.Option(
            "--ulog",
            help="Write the same flight as a PX4 ULog (.ulg), with the truth (the whole --duration,"
            " at once).",
        ),
    ] = None,
    bin_path: Annotated[
        Path | None,
        typer.Option(
            "--bin",
            help="Write the same flight as an ArduPilot DataFlash log (.bin), with the truth"
            " (SIM, SIM2), at ArduPlane's logging rates.",
        ),
    ] = None,
    duration: SimDuration = 300.0,
    wind_speed: WindSpeed = 5.0,
    wind_from: WindFrom = 270.0,
    veer: Annotated[
        float,
        typer.Option(
            "--wind-veer", help="Wind veer rate [deg/min] (clockwise +).", min=-360.0, max=360.0
        ),
    ] = 0.0,
    speedup: Annotated[
        float,
        typer.Option("--speedup", help="Flight seconds per real second (live only).", min=0.01),
    ] = 1.0,
    plan: Annotated[
        PlanChoice, typer.Option("--plan", help="The flight plan.", case_sensitive=True)
    ] = DEFAULT_PLAN,
    sysid: Annotated[int, typer.Option("--sysid", help="MAVLink system id.", min=1, max=255)] = 1,
    replay_logs: Annotated[
        Path | None,
        typer.Option(
            "--replay-logs", help="Write the small demo logs (calm, crosswind, turns) here."
        ),
    ] = None,
    overwrite: Overwrite = False,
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
            replace_outputs(
                [("--replay-logs", replay_logs / f"{name}.tlog") for name in sim.REPLAY_LOGS],
                overwrite,
            )
            results = sim.write_replay_logs(replay_logs)
            for name, r in results.items():
                out.print(f"wrote {r.path}: {r.frames} frames, {r.bytes / 1e6:.2f} MB ({name})")
            return
        cfg = sim_config(duration, wind_speed, wind_from, veer, plan.value, sysid)
        files = [("--tlog", tlog), ("--ulog", ulog), ("--bin", bin_path)]
        replace_outputs([(option, path) for option, path in files if path is not None], overwrite)
        if ulog is not None:
            from mavframes.sim.ulog import write_ulog

            r = write_ulog(ulog, config=cfg)
            out.print(f"wrote {r.path}: {r.frames} ULog messages, {r.bytes / 1e6:.1f} MB")
        if bin_path is not None:
            from mavframes.sim.dataflash import write_bin

            b = write_bin(bin_path, config=cfg)
            out.print(f"wrote {b.path}: {sum(b.counts.values())} records, {b.bytes / 1e6:.1f} MB")
        if (ulog is not None or bin_path is not None) and out_conn is None and tlog is None:
            return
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
        positive(speedup, "--speedup")
        conn = out_conn or sim.DEFAULT_CONNECTION
        from mavframes.ingest.link.connection import parse_connection

        parse_connection(conn)  # a clear error for a malformed string
        say(f"simulated autopilot on {conn} ({speedup:g}x); Ctrl-C to stop")
        r = sim.serve(
            conn, config=cfg, speedup=speedup, duration_s=duration, tlog=tlog,
            extra_streams=bool(extra_streams),
        )  # fmt: skip
        out.print(
            f"sent {sum(r.sent.values())} messages over {r.flight_time_s:.1f} s of flight"
            f" ({r.stopped_by}); ground-station heartbeats received: {r.gcs_heartbeats}"
        )
