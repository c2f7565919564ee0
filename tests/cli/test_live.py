"""End to end, live: the simulated autopilot -> real UDP on 127.0.0.1 -> ``mavframes live``.

Both are real processes started through the real entry point. The recording and the export
are held to the simulator's own truth: ``Flight(config).truth(t)`` at the boot times of the
exported rows, the same flight the simulator flew (it is deterministic in its config).

Tolerances: the live path aligns each attitude sample on the boot clock exactly as replay does
(it waits for the next attitude sample, so the velocity and wind of the same cycle have
arrived), so only telemetry quantisation separates it from the truth: float32 angles and
velocities, the sim's 10-25 Hz sampling of a smooth flight. The largest errors measured are
about 0.003 deg and 1 mm/s; 0.02 deg and 0.01 m/s leave a margin, and any convention slip
(sign, frame, from/toward) is off by degrees or metres per second.
"""

from __future__ import annotations

import os
import signal
import subprocess

import numpy as np
import psutil
import pyarrow.parquet as pq
import pytest

from mavframes import frames
from mavframes.sim import Flight, SimConfig

from support.cli import BODY, export_angle_errors_deg, mavframes, spawn, start
from support.ports import free_tcp_port, free_udp_port
from support.proc import READY_TIMEOUT_S, accepts, wait_until
from support.rrd import Recording, rows_saved

LIVE_SIM = SimConfig(duration_s=40.0, wind_speed_mps=8.0, wind_from_deg=300.0)


def _simulate(port: int, *extra: str, duration: float = 40.0, speedup: float = 4.0):
    return mavframes(
        "simulate", "--out", f"udpout:127.0.0.1:{port}", "--duration", duration,
        "--speedup", speedup, "--wind-speed", "8", "--wind-from", "300", *extra,
        timeout=120,
    )  # fmt: skip


@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("live")
    port = free_udp_port()
    mon = start(
        "live", f"udpin:127.0.0.1:{port}", "--rrd", tmp / "live.rrd",
        "--export", tmp / "live.parquet", env={"RUST_LOG": None},  # as a user's shell has it
    )  # fmt: skip
    mon.wait_for("listening on")  # the monitor's socket is bound and its handlers are in place
    sim = _simulate(port)  # the whole flight, then the simulator ends
    mon.signal(signal.SIGINT)  # the flight is over: stop the monitor
    out, err = mon.finish()
    return tmp, mon.returncode, out, err, sim


def test_live_run_ends_cleanly_and_the_autopilot_heard_the_ground_station(live_run):
    tmp, code, out, err, sim = live_run
    assert code == 0, err
    assert sim.returncode == 0, sim.stderr
    # The monitor sent heartbeats and stream requests like a ground station.
    beats = int(sim.stdout.split("heartbeats received:")[1].split()[0])
    assert beats >= 5
    assert "0 bad frames" in out and "FIXED_WING / ARDUPILOTMEGA" in out
    assert (tmp / "live.rrd").is_file() and (tmp / "live.parquet").is_file()
    # the footer-less live .rrd is on purpose: rerun-sdk's warning about it is not shown
    assert "write_footer" not in err and "WARN" not in err, err


def test_live_export_matches_the_simulators_truth(live_run):
    tmp, *_ = live_run
    t = pq.read_table(tmp / "live.parquet").to_pydict()
    tb = np.asarray(t["time_boot_s"])
    truth = Flight(LIVE_SIM).truth(tb - LIVE_SIM.boot_offset_s)
    # The monitor asked for ATTITUDE at 25 Hz (the simulator's default is 10 Hz): honoured.
    rate = 1.0 / np.median(np.diff(tb))
    assert 24.0 < rate < 26.0
    # It sends at its own rate until the request arrives (later on a busy machine), then the
    # 25 Hz samples reach the export (2 % lost at most), from a switch in the first half.
    first = int(np.argmax(np.abs(np.diff(tb) - 0.04) < 0.005))
    fast = tb[first:]
    assert len(fast) >= 0.98 * (25 * (fast[-1] - fast[0]) + 1), (first, len(fast))
    assert fast[-1] - fast[0] > 0.5 * LIVE_SIM.duration_s
    ok = np.isfinite(np.asarray(t["alpha_deg"]))
    assert ok.mean() > 0.95  # all but the first rows, before velocity and wind arrived
    # The last rows had no successor when the flight stopped: their velocity is held (the
    # latest, up to 0.1 s old, within the staleness limit): causal, and off by that much.
    ok &= tb <= tb[-1] - 0.2
    turning = np.abs(np.rad2deg(truth.bank_wind)) > 10.0
    assert (ok & turning).sum() > 100  # the comparison covers a coordinated turn
    for col, err in export_angle_errors_deg(t, truth, ok).items():
        assert err < 0.02, col
    np.testing.assert_allclose(np.asarray(t["airspeed_mps"])[ok], truth.airspeed[ok], atol=0.01)
    wind = np.stack([t["wind_n_mps"], t["wind_e_mps"], t["wind_d_mps"]], axis=1)[ok]
    np.testing.assert_allclose(wind, truth.wind_ned[ok], atol=0.01)


def test_live_recording_holds_every_exported_row(live_run):
    tmp, *_ = live_run
    n = pq.read_table(tmp / "live.parquet").num_rows
    rec = Recording(tmp / "live.rrd", footer=False)
    body = rec.column(BODY, "Transform3D:quaternion")
    assert len(body) == n
    # The logged attitude is the truth's: R_body_from_ned^T as Rerun's parent_from_child.
    t = pq.read_table(tmp / "live.parquet").to_pydict()
    truth = Flight(LIVE_SIM).truth(np.asarray(t["time_boot_s"]) - LIVE_SIM.boot_offset_s)
    v1 = rec.column("/world/sys1_comp1/vehicle/v1", "Transform3D:quaternion")
    x, y, z, w = np.asarray([c[0] for c in v1.cells]).T
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))  # rotation about down
    assert np.max(np.abs(frames.wrap_pi(yaw - truth.yaw))) < 1e-4


def test_passive_monitor_sends_nothing(tmp_path):
    port = free_udp_port()
    mon = start("live", f"udpin:127.0.0.1:{port}", "--passive", "--rrd", tmp_path / "p.rrd",
                "--export", tmp_path / "p.parquet")  # fmt: skip
    mon.wait_for("listening on")
    sim = _simulate(port, duration=16.0, speedup=4.0)
    mon.signal(signal.SIGINT)
    out, err = mon.finish()
    assert mon.returncode == 0, err
    assert "heartbeats received: 0" in sim.stdout
    # Nobody asked for 25 Hz: the attitude stays at the simulator's default 10 Hz.
    tb = pq.read_table(tmp_path / "p.parquet").column("time_boot_s").to_numpy()
    assert len(tb) > 50 and 9.0 < 1.0 / np.median(np.diff(tb)) < 11.0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_a_signal_flushes_and_closes_the_recording(tmp_path, sig):
    port = free_udp_port()
    mon = start("live", f"udpin:127.0.0.1:{port}", "--rrd", tmp_path / "s.rrd")
    mon.wait_for("listening on")
    sim = spawn("simulate", "--out", f"udpout:127.0.0.1:{port}", "--duration", "600")
    try:
        mon.wait_for("receiving sys1_comp1")  # rows are being logged
        mon.signal(sig)
        out, err = mon.finish()
    finally:
        sim.terminate()
        sim.communicate(timeout=30)
    assert mon.returncode == 0, err
    n = int(out.split(" attitude samples")[0].rsplit(",", 1)[1])
    assert n >= 1
    rec = Recording(tmp_path / "s.rrd", footer=False)  # a live .rrd has no footer
    assert len(rec.column(BODY, "Transform3D:quaternion")) == n


def test_spawn_without_a_display_records_to_a_file(sim_log, tmp_path):
    path, res = sim_log
    r = mavframes("replay", path, "--spawn", "--rrd", tmp_path / "fallback.rrd", cwd=tmp_path,
                  env={"DISPLAY": None, "WAYLAND_DISPLAY": None})  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "no display" in r.stderr
    rec = Recording(tmp_path / "fallback.rrd")
    assert len(rec.column(BODY, "Transform3D:quaternion")) == res.counts[1]["ATTITUDE"]


def _listening(pid: int) -> dict[int, str]:
    procs = [psutil.Process(pid), *psutil.Process(pid).children(recursive=True)]
    return {
        c.laddr.port: c.laddr.ip
        for p in procs
        for c in p.net_connections(kind="tcp")
        if c.status == psutil.CONN_LISTEN
    }


def test_serve_listens_on_loopback_only_until_interrupted(sim_log):
    path, _ = sim_log
    grpc_port, web_port = free_tcp_port(), free_tcp_port()
    proc = start(
        "replay", path, "--serve", "--grpc-port", grpc_port, "--web-port", web_port
    )  # fmt: skip
    try:
        proc.wait_for("serving")
        ports = _listening(proc.proc.pid)
        assert {grpc_port, web_port} <= set(ports), ports  # gRPC server and web viewer
        assert set(ports.values()) == {"127.0.0.1"}
    finally:
        proc.signal(signal.SIGINT)
        _, err = proc.finish()
    assert proc.returncode == 0, err
    assert f"web viewer at http://127.0.0.1:{web_port}/" in err
    assert f"gRPC server at rerun+http://127.0.0.1:{grpc_port}/proxy" in err


def _viewer_receiving(saved):
    """A real Rerun viewer process on a free port on 127.0.0.1 saving what it gets; its URL."""
    from mavframes.sinks.rerun_open import rerun_executable

    port = free_tcp_port()
    viewer = subprocess.Popen(
        [str(rerun_executable()), "--port", str(port), "--bind", "127.0.0.1", "--save", str(saved)],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        env={**os.environ, "RERUN_APP_ONLY": "true"},
    )  # fmt: skip
    wait_until(lambda: accepts(port), f"the viewer on port {port}")
    return viewer, f"rerun+http://127.0.0.1:{port}/proxy"


def _wait_saved(saved, rows: int) -> None:
    """Wait until the viewer has saved ``rows`` body rows (a count, not a pause)."""
    wait_until(lambda: rows_saved(saved, BODY) >= rows, f"{rows} rows in {saved}", poll_s=0.2)


def _stop(viewer) -> None:
    viewer.send_signal(signal.SIGINT)
    viewer.wait(timeout=READY_TIMEOUT_S)


def test_connect_streams_to_a_running_viewer(sim_log, tmp_path):
    path, res = sim_log
    saved = tmp_path / "viewer.rrd"
    viewer, url = _viewer_receiving(saved)
    try:
        r = mavframes("replay", path, "--connect", url)
        assert r.returncode == 0, r.stderr
        _wait_saved(saved, res.counts[1]["ATTITUDE"])
    finally:
        _stop(viewer)
    body = Recording(saved, footer=False).column(BODY, "Transform3D:quaternion")
    assert len(body) == res.counts[1]["ATTITUDE"]
    # A URL that is not Rerun's is a one-line error.
    bad = mavframes("replay", path, "--connect", "http://127.0.0.1:1")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr


def test_the_live_demo_flies_the_simulator_into_a_viewer(tmp_path):
    saved = tmp_path / "demo_viewer.rrd"
    viewer, url = _viewer_receiving(saved)
    try:
        r = mavframes("demo", "--connect", url, "--duration", "20", "--speedup", "5",
                      "--rrd", tmp_path / "demo_live.rrd")  # fmt: skip
        assert r.returncode == 0, r.stderr
        n = int(r.stdout.split(" attitude samples")[0].rsplit(",", 1)[1])
        _wait_saved(saved, n)
    finally:
        _stop(viewer)
    received = Recording(saved, footer=False).column(BODY, "Transform3D:quaternion")
    assert len(received) == n
    # the monitor asked for 25 Hz and the simulator obliged: on the flight's own clock, so the
    # count does not depend on how soon a busy machine delivered the request
    t_boot_s = np.sort(received.boot_time_ns[received.boot_time_ns >= 0]) / 1e9
    last_s = t_boot_s[t_boot_s >= t_boot_s[-1] - 5.0]
    assert np.median(np.diff(last_s)) == pytest.approx(0.04, abs=0.002)
    assert len(last_s) >= 0.9 * 25 * 5
    assert (
        len(
            Recording(tmp_path / "demo_live.rrd", footer=False).column(
                BODY, "Transform3D:quaternion"
            )
        )
        == n
    )


def test_live_without_a_connection_uses_the_configured_one(tmp_path):
    port = free_udp_port()
    cfg = tmp_path / "link.toml"
    cfg.write_text(f'[link]\nconnection = "udpin:127.0.0.1:{port}"\n')
    mon = start("live", "--config", cfg, "--rrd", tmp_path / "c.rrd")
    mon.wait_for(f"listening on udpin:127.0.0.1:{port}")
    mon.signal(signal.SIGINT)
    out, err = mon.finish()
    assert mon.returncode == 0, err
    assert f"udpin:127.0.0.1:{port}: 0 messages" in out
