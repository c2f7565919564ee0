"""Tlog decoder speed and memory against pymavlink, on a 1-hour ArduPlane-like log.

Usage: python bench/bench_decode.py [--duration-s 3600] [--seed 1] [--repeats 3]

The log (about 536,000 frames, 22 MB for one hour) comes from the built-in simulator
``mavframes.sim.write_tlog`` when it is importable, else from :func:`generate_tlog` below
(pymavlink's encoder, 25 ArduPlane message types at ArduPlane's stream rates, ~139 frames/s). It
is cached in
the temp directory, keyed by generator, duration and seed, so reruns skip the generation.

The decoder runs in a child process (best of ``--repeats``; peak memory as the child's
``ru_maxrss`` and the tracemalloc peak of one more decode); pymavlink's
``mavlink_connection(path).recv_match(type=WANTED)`` loop runs over the same file. The script
checks that both kept the same frames (counts per type, and every field, timestamp and source
id of about 1 in 500 messages) and exits non-zero if that or a goal fails.
Goals: at least 30x faster than pymavlink, peak memory below 300 MB.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import struct
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

GOAL_RATIO = 30.0
GOAL_PEAK_MB = 300.0
SPOT_EVERY = 499  # every 499th message of each type is compared field by field

# --- the log -----------------------------------------------------------------------------------

#: ArduPlane-like stream: message -> rate [Hz] (SR*_ defaults of a plane on a telemetry link).
FALLBACK_RATES_HZ = {
    "HEARTBEAT": 1,
    "ATTITUDE": 10,
    "AHRS2": 10,
    "AOA_SSA": 10,
    "SIMSTATE": 10,
    "VFR_HUD": 10,
    "GLOBAL_POSITION_INT": 10,
    "LOCAL_POSITION_NED": 10,
    "SYS_STATUS": 4,
    "POWER_STATUS": 4,
    "MEMINFO": 4,
    "MISSION_CURRENT": 4,
    "GPS_RAW_INT": 4,
    "NAV_CONTROLLER_OUTPUT": 4,
    "RAW_IMU": 4,
    "SCALED_IMU2": 4,
    "SCALED_PRESSURE": 4,
    "SERVO_OUTPUT_RAW": 4,
    "RC_CHANNELS": 4,
    "AHRS": 4,
    "WIND": 4,
    "SYSTEM_TIME": 4,
    "BATTERY_STATUS": 4,
    "EKF_STATUS_REPORT": 4,
    "VIBRATION": 4,
}


def _fallback_message(mav2, name: str, t_s: float, rng: np.random.Generator):
    """One message of a simple circling flight (values only need to look plausible)."""
    ms = int(t_s * 1000)
    psi = (0.05 * t_s) % (2 * math.pi) - math.pi
    vn, ve = 22 * math.cos(psi), 22 * math.sin(psi)
    noise = float(rng.normal(0, 0.01))
    m = mav2
    if name == "HEARTBEAT":
        return m.MAVLink_heartbeat_message(1, 3, 217, 10, 4, 3)
    if name == "ATTITUDE":
        return m.MAVLink_attitude_message(ms, 0.3 + noise, 0.05, psi, 0.01, 0.0, 0.05)
    if name == "AHRS2":
        return m.MAVLink_ahrs2_message(0.3, 0.05, psi, 100.0, -353_000_000, 1_490_000_000)
    if name == "AOA_SSA":
        return m.MAVLink_aoa_ssa_message(ms * 1000, 4.0 + noise, 0.5)
    if name == "SIMSTATE":
        return m.MAVLink_simstate_message(0.3, 0.05, psi, 0, 0, 9.8, 0, 0, 0.05, -353_000_000, 0)
    if name == "VFR_HUD":
        return m.MAVLink_vfr_hud_message(21.5, 22.0, int(math.degrees(psi)) % 360, 45, 100.0, 0.1)
    if name == "GLOBAL_POSITION_INT":
        hdg = int(math.degrees(psi) * 100) % 36000
        lat, lon, v_cms = -353_000_000, 1_490_000_000, (int(vn * 100), int(ve * 100), -10)
        return m.MAVLink_global_position_int_message(ms, lat, lon, 684_000, 100_000, *v_cms, hdg)
    if name == "LOCAL_POSITION_NED":
        return m.MAVLink_local_position_ned_message(ms, 400 * math.sin(psi), 0, -100, vn, ve, 0.1)
    if name == "SYS_STATUS":
        sensors = (0x3FF, 0x3FF, 0x3FF)
        return m.MAVLink_sys_status_message(*sensors, 300, 12600, 1500, 80, 0, 0, 0, 0, 0, 0)
    if name == "POWER_STATUS":
        return m.MAVLink_power_status_message(5000, 5100, 3)
    if name == "MEMINFO":
        return m.MAVLink_meminfo_message(4000, 65535)
    if name == "MISSION_CURRENT":
        return m.MAVLink_mission_current_message(3)
    if name == "GPS_RAW_INT":
        return m.MAVLink_gps_raw_int_message(
            ms * 1000, 3, -353_000_000, 1_490_000_000, 684_000, 121, 200, 2200, 9000, 10
        )
    if name == "NAV_CONTROLLER_OUTPUT":
        return m.MAVLink_nav_controller_output_message(10.0, 2.0, 90, 95, 250, 0.5, 0.1, 0.2)
    if name == "RAW_IMU":
        return m.MAVLink_raw_imu_message(ms * 1000, 10, -5, -1000, 1, 2, 3, 200, 40, -400)
    if name == "SCALED_IMU2":
        return m.MAVLink_scaled_imu2_message(ms, 10, -5, -1000, 1, 2, 3, 200, 40, -400)
    if name == "SCALED_PRESSURE":
        return m.MAVLink_scaled_pressure_message(ms, 1001.2 + noise, 0.3, 2150)
    if name == "SERVO_OUTPUT_RAW":
        return m.MAVLink_servo_output_raw_message(ms * 1000, 0, 1500, 1500, 1600, 1500, 0, 0, 0, 0)
    if name == "RC_CHANNELS":
        return m.MAVLink_rc_channels_message(ms, 8, *([1500] * 18), 255)
    if name == "AHRS":
        return m.MAVLink_ahrs_message(0.001, 0.001, 0.001, 0.0, 0.0, 0.02, 0.1)
    if name == "WIND":
        return m.MAVLink_wind_message(-90.0 + noise, 8.0, 0.0)
    if name == "SYSTEM_TIME":
        return m.MAVLink_system_time_message(int(1.7e15) + ms * 1000, ms)
    if name == "BATTERY_STATUS":
        return m.MAVLink_battery_status_message(
            0, 1, 1, 2150, [4200, 4200, 4200] + [65535] * 7, 1500, -1, -1, 80
        )
    if name == "EKF_STATUS_REPORT":
        return m.MAVLink_ekf_status_report_message(0x3FF, 0.1, 0.1, 0.1, 0.05, 0.0)
    if name == "VIBRATION":
        return m.MAVLink_vibration_message(ms * 1000, 0.5, 0.5, 0.7, 0, 0, 0)
    raise KeyError(name)


class _Frames:
    """A file-like sink for ``MAVLink.send`` that keeps the last frame."""

    last = b""

    def write(self, buf: bytes) -> None:
        self.last = bytes(buf)


def generate_tlog(path: Path, duration_s: float, seed: int) -> int:
    """Write an ArduPlane-like log with pymavlink's encoder; returns the number of frames."""
    from pymavlink.dialects.v20 import ardupilotmega as mav2

    rng = np.random.default_rng(seed)
    sink = _Frames()
    mav = mav2.MAVLink(sink, srcSystem=1, srcComponent=1)
    t0_us = 1_700_000_000_000_000
    events = []
    for hz in FALLBACK_RATES_HZ.values():
        n = int(duration_s * hz)
        phase = float(rng.uniform(0, 1.0 / hz))
        events.append((np.arange(n) / hz + phase, np.full(n, len(events))))
    t_all = np.concatenate([e[0] for e in events])
    k_all = np.concatenate([e[1] for e in events])
    order = np.argsort(t_all, kind="stable")
    names = list(FALLBACK_RATES_HZ)
    pack = struct.Struct(">Q").pack
    with open(path, "wb") as out:
        parts = []
        for i in order:
            t_s = float(t_all[i])
            mav.send(_fallback_message(mav2, names[k_all[i]], t_s, rng))
            parts.append(pack(t0_us + int(t_s * 1e6)) + sink.last)
            if len(parts) >= 65536:
                out.write(b"".join(parts))
                parts.clear()
        out.write(b"".join(parts))
    return len(order)


def ensure_log(duration_s: float, seed: int) -> tuple[Path, str]:
    """The cached benchmark log and the name of the generator that wrote it."""
    try:
        from mavframes.sim import write_tlog
    except ImportError:
        write_tlog = None
    generator = "sim" if write_tlog is not None else "fallback"
    folder = Path(tempfile.gettempdir()) / "mavframes-bench"
    folder.mkdir(exist_ok=True)
    path = folder / f"decode_{generator}_{duration_s:g}s_seed{seed}.tlog"
    if not path.is_file() or path.stat().st_size == 0:
        tmp = path.with_suffix(".part")
        t0 = time.perf_counter()
        if write_tlog is not None:
            write_tlog(tmp, duration_s=duration_s, seed=seed)
        else:
            generate_tlog(tmp, duration_s, seed)
        tmp.replace(path)
        print(f"generated {path} with {generator} in {time.perf_counter() - t0:.1f} s")
    return path, generator


# --- the two readers ---------------------------------------------------------------------------


def child_decode(path: str, repeats: int) -> None:
    """Run in the child: time the decoder, then measure its memory; print one JSON line."""
    from mavframes.ingest.logs.tlog import decode_tlog

    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        log = decode_tlog(path)
        times.append(time.perf_counter() - t0)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    del log
    tracemalloc.start()
    log = decode_tlog(path)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    out = {
        "times_s": times,
        "maxrss_mb": rss,
        "rss_before_mb": rss0,
        "tracemalloc_peak_mb": peak / 2**20,
        "frames": log.stats.frames_seen,
        "wanted": log.stats.frames_wanted,
    }
    print(json.dumps(out))


def pymavlink_read(path: Path, types: list[str]):
    """pymavlink's loop: counts per type, a sample of messages, and the time it took."""
    os.environ["MAVLINK20"] = "1"  # pymavlink's v2 dialect, as the decoder uses
    from pymavlink import mavutil

    counts = dict.fromkeys(types, 0)
    sample: dict[str, list[tuple[int, object]]] = {t: [] for t in types}
    t0 = time.perf_counter()
    conn = mavutil.mavlink_connection(str(path), robust_parsing=True, dialect="ardupilotmega")
    while True:
        m = conn.recv_match(type=types)
        if m is None:
            break
        name = m.get_type()
        k = counts[name]
        if k % SPOT_EVERY == 0:
            sample[name].append((k, m))
        counts[name] = k + 1
    elapsed = time.perf_counter() - t0
    conn.close()
    return counts, sample, elapsed


def compare(log, counts, sample) -> list[str]:
    """Differences between the decoder's columns and pymavlink's messages."""
    problems = []
    for name, n in counts.items():
        cols = log.messages[name]
        if len(cols["t_unix_s"]) != n:
            problems.append(f"{name}: {len(cols['t_unix_s'])} rows, pymavlink {n}")
            continue
        for k, m in sample[name]:
            if cols["t_unix_s"][k] != m._timestamp:
                problems.append(f"{name}[{k}] timestamp")
            if (cols["sysid"][k], cols["compid"][k]) != (m.get_srcSystem(), m.get_srcComponent()):
                problems.append(f"{name}[{k}] source")
            for f in m.get_fieldnames():
                a, b = np.asarray(getattr(m, f)), cols[f][k]
                same = np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
                if not same:
                    problems.append(f"{name}[{k}].{f}: {b!r} != pymavlink {a!r}")
    return problems


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=3600.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child_decode(args.child, args.repeats)
        return 0

    from mavframes.ingest.dialect import wanted_types
    from mavframes.ingest.logs.tlog import decode_tlog

    path, generator = ensure_log(args.duration_s, args.seed)
    size_mb = path.stat().st_size / 1e6
    child = subprocess.run(
        [sys.executable, __file__, "--child", str(path), "--repeats", str(args.repeats)],
        check=True,
        capture_output=True,
        text=True,
    )
    ours = json.loads(child.stdout.strip().splitlines()[-1])
    t_ours = min(ours["times_s"])

    types = list(wanted_types())
    counts, sample, t_pym = pymavlink_read(path, types)
    problems = compare(decode_tlog(path, types=types), counts, sample)

    ratio = t_pym / t_ours
    frames = ours["frames"]
    print(f"log: {path.name} ({generator} generator), {size_mb:.1f} MB, {frames:,} frames")
    print(
        f"mavframes decode_tlog: {t_ours:.3f} s (best of {len(ours['times_s'])}), "
        f"{frames / t_ours:,.0f} frames/s, {size_mb / t_ours:.0f} MB/s, "
        f"{ours['wanted']:,} wanted frames"
    )
    print(
        f"pymavlink recv_match:  {t_pym:.3f} s, {frames / t_pym:,.0f} frames/s "
        f"({sum(counts.values()):,} wanted frames)"
    )
    print(f"ratio: {ratio:.1f}x")
    print(
        f"peak memory of the decoding process: {ours['maxrss_mb']:.0f} MB maxrss "
        f"({ours['rss_before_mb']:.0f} MB after imports), tracemalloc peak "
        f"{ours['tracemalloc_peak_mb']:.0f} MB"
    )
    spot = sum(len(v) for v in sample.values())
    print(
        f"parity: counts of {len(counts)} types, {spot} messages compared field by field: "
        + ("identical" if not problems else f"{len(problems)} differences")
    )
    for p in problems[:20]:
        print("  ", p)
    ok_speed = ratio >= GOAL_RATIO
    ok_mem = ours["maxrss_mb"] < GOAL_PEAK_MB
    print(f"goal >= {GOAL_RATIO:.0f}x faster: {'met' if ok_speed else 'NOT met'}")
    print(f"goal peak < {GOAL_PEAK_MB:.0f} MB: {'met' if ok_mem else 'NOT met'}")
    return 0 if (ok_speed and ok_mem and not problems) else 1


if __name__ == "__main__":
    sys.exit(main())
