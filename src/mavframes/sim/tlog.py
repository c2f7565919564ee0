"""Simulated flights written as telemetry logs (``.tlog``), and the small replay logs.

A tlog is what a ground station records: for every MAVLink frame, its receive time as an 8-byte
big-endian count of microseconds since 1970, then the frame's bytes. Here the time is the sim's
own wall clock (``start_unix_s + boot_offset_s + t``), so it agrees exactly with every
``time_boot_ms`` in the frames. Several vehicles are interleaved in time order in one file.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from mavframes.sim.autopilot import Autopilot
from mavframes.sim.config import SimConfig
from mavframes.sim.flight import Flight, Truth
from mavframes.sim.messages import MESSAGES

_CHUNK_MS = 60_000
_TS = struct.Struct(">Q")
ATTITUDE_ID = MESSAGES["ATTITUDE"].msg_id

#: The replay logs :func:`write_replay_logs` writes: file stem -> configuration (no extra streams).
REPLAY_LOGS: dict[str, SimConfig] = {
    "calm": SimConfig(duration_s=300.0, wind_speed_mps=0.0, plan="tour"),
    "crosswind": SimConfig(
        duration_s=120.0,
        wind_speed_mps=8.0,
        wind_from_deg=270.0,
        start_heading_deg=0.0,
        plan="straight",
    ),
    "turns": SimConfig(
        duration_s=180.0,
        wind_speed_mps=6.0,
        wind_from_deg=200.0,
        wind_veer_deg_per_min=10.0,
        plan="orbits",
    ),
}


@dataclass
class SimResult:
    """What :func:`write_tlog` wrote, and the truth to hold a decoder to.

    ``counts[sysid][message name]`` frames per type; ``flights[sysid]`` the flight (its
    ``truth(t_s)`` gives the exact state at any flight time); ``truth[sysid]`` the truth at the
    times that vehicle's ATTITUDE messages were sent (a 10 Hz grid if ATTITUDE was off).
    """

    path: Path
    frames: int
    bytes: int
    counts: dict[int, dict[str, int]]
    flights: dict[int, Flight]
    truth: dict[int, Truth]
    elapsed_s: float


def _configs(
    config: SimConfig | Sequence[SimConfig] | None, duration_s: float | None, seed: int | None
) -> list[SimConfig]:
    if config is None:
        configs = [SimConfig()]
    elif isinstance(config, SimConfig):
        configs = [config]
    else:
        configs = list(config)
        if not configs:
            raise ValueError("config must name at least one vehicle")
    if duration_s is not None:
        configs = [replace(c, duration_s=float(duration_s)) for c in configs]
    if seed is not None:
        configs = [replace(c, seed=int(seed) + k) for k, c in enumerate(configs)]
    sysids = [c.sysid for c in configs]
    if len(set(sysids)) != len(sysids):
        raise ValueError(f"every vehicle needs its own sysid, got {sysids}")
    return configs


def write_tlog(
    path: str | Path,
    duration_s: float | None = None,
    config: SimConfig | Sequence[SimConfig] | None = None,
    extra_streams: bool = True,
    progress: Callable[[float, float], None] | None = None,
    seed: int | None = None,
) -> SimResult:
    """Simulate one or more vehicles and write everything they send to a ``.tlog``.

    Parameters
    ----------
    path
        File to (over)write.
    duration_s
        Flight time [s] of every vehicle; ``None`` keeps each config's ``duration_s``.
    config
        One :class:`SimConfig`, several (one per vehicle, distinct sysids), or ``None`` for the
        default vehicle.
    extra_streams
        Also send the rest of ArduPlane's stream messages (SYS_STATUS, RAW_IMU, ...), about 149
        frames/s in all; ``False`` sends only the primary messages (about 67 frames/s).
    progress
        Called as ``progress(done_s, total_s)`` after each minute of wall clock is written.
    seed
        Overrides the configs' seeds (vehicle k gets ``seed + k``).
    """
    started = time.perf_counter()
    configs = _configs(config, duration_s, seed)
    pilots = [Autopilot(c, extra_streams=extra_streams) for c in configs]
    starts_ms = [c.start_unix_us // 1000 + c.boot_offset_ms for c in configs]
    base_ms = min(starts_ms)
    offsets = [s - base_ms for s in starts_ms]
    durations_ms = [int(round(c.duration_s * 1000.0)) for c in configs]
    end_ms = max(o + d for o, d in zip(offsets, durations_ms, strict=True))
    path = Path(path)
    n_frames = n_bytes = 0
    attitude_ms: dict[int, list[np.ndarray]] = {c.sysid: [] for c in configs}
    with open(path, "wb") as out:
        for g0 in range(0, end_ms, _CHUNK_MS):
            g1 = min(g0 + _CHUNK_MS, end_ms)
            ts_parts, frame_parts = [], []
            for pilot, off, dur in zip(pilots, offsets, durations_ms, strict=True):
                t0, t1 = max(g0 - off, 0), min(g1 - off, dur)
                if t1 <= t0:
                    continue
                t_ms, msgs = pilot.messages(t0, t1)
                ts_parts.append(pilot.wall_us(t_ms))
                frame_parts.extend([pilot.pack(m) for m in msgs])
                is_att = np.fromiter((m.id == ATTITUDE_ID for m in msgs), bool, len(msgs))
                attitude_ms[pilot.config.sysid].append(t_ms[is_att])
            if not frame_parts:
                continue
            ts_all = np.concatenate(ts_parts)
            order = np.argsort(ts_all, kind="stable").tolist()
            ts_list = ts_all.tolist()
            pack = _TS.pack
            buf = b"".join([pack(ts_list[i]) + frame_parts[i] for i in order])
            out.write(buf)
            n_frames += len(order)
            n_bytes += len(buf)
            if progress is not None:
                progress(g1 / 1000.0, end_ms / 1000.0)
    flights = {p.config.sysid: p.flight for p in pilots}
    truth = {}
    for p in pilots:
        t_ms = np.concatenate(attitude_ms[p.config.sysid]) if attitude_ms[p.config.sysid] else []
        if len(t_ms) == 0:
            t_ms = np.arange(0, int(round(p.config.duration_s * 1000)), 100)
        truth[p.config.sysid] = p.flight.truth(np.asarray(t_ms) / 1000.0)
    return SimResult(
        path=path,
        frames=n_frames,
        bytes=n_bytes,
        counts={p.config.sysid: dict(p.sent) for p in pilots},
        flights=flights,
        truth=truth,
        elapsed_s=time.perf_counter() - started,
    )


def write_replay_logs(folder: str | Path) -> dict[str, SimResult]:
    """Write the small replay logs of :data:`REPLAY_LOGS` (``calm``, ``crosswind``, ``turns``)
    into ``folder`` (created if missing) as ``<name>.tlog``, without the extra streams.

    Together they are well under 2 MB. Returns name -> :class:`SimResult`.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    return {
        name: write_tlog(folder / f"{name}.tlog", config=cfg, extra_streams=False)
        for name, cfg in REPLAY_LOGS.items()
    }
