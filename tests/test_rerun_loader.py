"""The Rerun data loader, called as the viewer calls it, and the real viewer opening logs with it.

* The installed console scripts run with Rerun's arguments (``DataLoaderSettings.to_cli_args``
  of rerun 0.41); their standard output is read back with rerun-sdk as a recording.
* The real ``rerun`` executable of rerun-sdk, with the scripts on its ``PATH``, opens a log
  the way a user does: ``rerun --save`` (no window) and ``rerun --headless`` (the viewer's UI
  offscreen, asked over its gRPC control API what it loaded and laid out).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mavframes.ingest.logs.sources import FORMATS
from mavframes.rerun_loader import INCOMPATIBLE

from support.ports import free_tcp_port
from support.rrd import Recording
from support.shared import SHARED_TLOGS

BIN = Path(sys.executable).parent
IMPORTER = BIN / "rerun-importer-mavframes"
LOADER = BIN / "rerun-loader-mavframes"
SHARED = SHARED_TLOGS.parent
#: One real log per registered format.
SAMPLES = {
    "tlog": SHARED / "tlogs" / "ap_plane45_sitl_arspd.tlog",
    "ulog": SHARED / "ulog" / "px4_vtol_bench_cubeorange.ulg",
    "dataflash": SHARED / "dataflash" / "ap_plane45_autotest_flying.BIN",
}
TLOG = SAMPLES["tlog"]


def _rerun_exe() -> Path:
    import rerun_cli

    return Path(rerun_cli.__file__).parent / "rerun"


def _scripts() -> None:
    for exe in (IMPORTER, LOADER):
        if not os.access(exe, os.X_OK):
            pytest.fail(f"{exe.name} is not installed: pip install -e . puts it beside python")


def _sample(path: Path) -> Path:
    if not path.is_file():
        msg = f"real log {path} is missing"
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)
    return path


def _run(exe: Path, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(exe), *map(str, args)], capture_output=True, timeout=120, cwd=cwd, check=False
    )


def _recording(tmp_path: Path, stdout: bytes) -> Recording:
    out = tmp_path / "stdout.rrd"
    out.write_bytes(stdout)
    return Recording(out)


def _rerun_env() -> dict[str, str]:
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}"}
    env.pop("RERUN_APP_ONLY", None)
    return env


# -- files that are not logs ---------------------------------------------------------------------


def test_other_files_are_turned_down_before_anything_heavy_loads(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("not a log\n")
    probe = (
        "import sys\n"
        "from mavframes.rerun_loader import main\n"
        f"code = main([{str(text)!r}, '--recording-id', 'r'])\n"
        "heavy = [m for m in ('numpy', 'pymavlink', 'rerun', 'pyarrow') if m in sys.modules]\n"
        "print(code, heavy)\n"
    )
    got = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert got.stdout.split() == [str(INCOMPATIBLE), "[]"]


@pytest.mark.parametrize("kind", ["text", "missing", "directory", "empty"])
def test_the_console_script_exits_66_with_nothing_on_stdout(tmp_path, kind):
    _scripts()
    path = {
        "text": tmp_path / "a.txt",
        "missing": tmp_path / "nope.tlog",
        "directory": tmp_path,
        "empty": tmp_path / "empty.tlog",
    }[kind]
    if kind == "text":
        path.write_text("hello\n")
    if kind == "empty":
        path.write_bytes(b"")
    got = _run(IMPORTER, path, "--recording-id", "r")
    assert got.returncode == INCOMPATIBLE
    assert got.stdout == b""


# -- a log, as the viewer calls the loader -------------------------------------------------------


def test_loader_writes_the_flight_with_rerun_arguments(tmp_path):
    _scripts()
    log = _sample(TLOG)
    args = [
        "--application-id", "my_app",
        "--opened-application-id", "other_app",
        "--recording-id", "rec_shared",
        "--opened-recording-id", "rec_open",
        "--time_sequence", "frame=3", "--sequence", "frame=3",
        "--time_timestamp_nanos", "t=1709203426123456789",
        "--some-future-flag",
    ]  # fmt: skip
    got = _run(IMPORTER, log, *args)
    assert got.returncode == 0, got.stderr.decode()
    rec = _recording(tmp_path, got.stdout)
    [entry] = rec.recordings
    assert (entry.application_id, entry.recording_id) == ("my_app", "rec_shared")
    assert {"boot_time", "log_time"} <= rec.timelines
    assert "/world/sys1_comp1/vehicle" in rec.entities
    assert "/plots/airspeed/sys1_comp1" in rec.entities
    attitude = rec.column("/world/sys1_comp1/vehicle/v1", "Transform3D:quaternion")
    assert len(attitude) > 400  # ~4 Hz ATTITUDE over the flight
    views = {v["name"]: v for v in rec.views()}
    assert views["Frames (NED)"]["origin"] == "/world"
    assert "Events" in views


def test_entity_path_prefix_moves_every_entity_and_the_layout(tmp_path):
    _scripts()
    got = _run(IMPORTER, _sample(TLOG), "--recording-id", "r", "--entity-path-prefix", "logs/a")
    assert got.returncode == 0, got.stderr.decode()
    rec = _recording(tmp_path, got.stdout)
    data = {e for e in rec.entities if not e.startswith("/__")}
    assert data and all(e.startswith("/logs/a/") for e in data), sorted(data)[:5]
    assert "/logs/a/world/sys1_comp1/vehicle" in data
    origins = {v["origin"] for v in rec.views()}
    assert "/logs/a/world" in origins and "/logs/a/plots/airspeed" in origins
    assert all(o.startswith("/logs/a/") for o in origins)


def test_the_older_name_leaves_the_file_to_the_newer_one():
    """Rerun 0.41 runs both prefixes; installed together, only one of them loads the log."""
    _scripts()
    log = _sample(TLOG)
    assert _run(LOADER, log, "--recording-id", "r").returncode == INCOMPATIBLE
    assert _run(IMPORTER, log, "--recording-id", "r").returncode == 0


def test_the_older_name_alone_loads_the_log(tmp_path):
    _scripts()
    alone = tmp_path / "bin"
    alone.mkdir()
    (alone / LOADER.name).symlink_to(LOADER)
    got = _run(alone / LOADER.name, _sample(TLOG), "--recording-id", "r")
    assert got.returncode == 0, got.stderr.decode()
    assert "/world/sys1_comp1/vehicle" in _recording(tmp_path, got.stdout).entities


def test_every_registered_format_has_a_sample():
    assert {f.name for f in FORMATS} <= set(SAMPLES)


@pytest.mark.parametrize("fmt", [f.name for f in FORMATS])
def test_loader_reads_every_registered_format(tmp_path, fmt):
    _scripts()
    got = _run(IMPORTER, _sample(SAMPLES[fmt]), "--recording-id", "r")
    assert got.returncode == 0, got.stderr.decode()
    rec = _recording(tmp_path, got.stdout)
    assert any(e.startswith("/world/") and e.endswith("/vehicle/v1") for e in rec.entities)
    assert {v["name"] for v in rec.views()} >= {"Frames (NED)", "Events"}


# -- the real viewer -----------------------------------------------------------------------------


def test_rerun_save_opens_a_log_through_the_loader(tmp_path):
    """``rerun --save out.rrd flight.tlog``: the viewer finds the loader on PATH and saves what
    it sent, layout included."""
    _scripts()
    out = tmp_path / "saved.rrd"
    got = subprocess.run(
        [str(_rerun_exe()), "--bind", "127.0.0.1", "--port", "0", "--save", str(out), str(TLOG)],
        env=_rerun_env(),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert got.returncode == 0, got.stderr[-2000:]
    rec = Recording(out, footer=False)
    [entry] = rec.recordings
    assert entry.application_id == TLOG.stem  # what the viewer asked for
    assert "/world/sys1_comp1/vehicle" in rec.entities
    assert {"Frames (NED)", "Map"} <= {v["name"] for v in rec.views()}


#: What the viewer says as it ends on a machine without a graphics adapter (wgpu's words).
NO_ADAPTER = "No graphics adapter was found"


def _skip_without_adapter(viewer_log: str) -> None:
    """Skip, with the viewer's own words, if it ended for want of a graphics adapter (in CI
    too: ``.ci/run`` installs the CPU Vulkan driver where it can, and says when it could not)."""
    said = [ln for ln in viewer_log.splitlines() if NO_ADAPTER in ln]
    if said:
        where = (
            " (in CI too: the CPU Vulkan driver .ci/run installs where it can is missing)"
            if os.environ.get("CI")
            else ""
        )
        words = said[0][said[0].index(NO_ADAPTER) :].split('"')[0]
        pytest.skip(f"the viewer needs a graphics adapter or the CPU Vulkan driver: {words}{where}")


def test_headless_viewer_opens_a_log_on_the_embedded_layout(tmp_path):
    """``rerun flight.tlog`` with the viewer's UI offscreen: one recording, both timelines,
    and the views of the embedded layout. Skipped, with the viewer's reason, on a machine
    without a graphics adapter (and without the CPU Vulkan driver, mesa-vulkan-drivers)."""
    _scripts()
    from rerun.experimental import ViewerClient

    port = free_tcp_port()
    env = {**_rerun_env(), "HOME": str(tmp_path), "XDG_DATA_HOME": str(tmp_path / "data")}
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    env.setdefault("WGPU_BACKEND", "vulkan")
    cmd = [str(_rerun_exe()), "--headless", "--bind", "127.0.0.1", "--port", str(port)]
    log = open(tmp_path / "viewer.log", "w")  # noqa: SIM115 - closed below
    viewer = subprocess.Popen([*cmd, "--hide-welcome-screen", str(TLOG)], env=env, stdout=log,
                              stderr=subprocess.STDOUT)  # fmt: skip
    try:
        client, state = None, None
        # Readiness: the control API answers, then the recording is loaded and laid out.
        for _ in range(600):
            if viewer.poll() is not None:
                _skip_without_adapter((tmp_path / "viewer.log").read_text(errors="replace"))
                raise AssertionError((tmp_path / "viewer.log").read_text()[-2000:])
            try:
                client = client or ViewerClient(f"rerun+http://127.0.0.1:{port}/proxy")
                state = client.get_state()
            except Exception:
                client = None
                time.sleep(0.1)
                continue
            if state.recordings and not state.loading and len(state.views) >= 12:
                break
            time.sleep(0.1)
        assert state is not None and state.recordings
        [recording] = state.recordings
        assert {t.name for t in recording.timelines} == {"boot_time", "log_time"}
        views = {(v.view_class, v.name, v.origin) for v in state.views}
        assert ("3D", "Frames (NED)", "/world") in views
        assert ("TimeSeries", "Airspeed V_a, VFR_HUD, TAS [m/s]", "/plots/airspeed") in views
        assert ("TextLog", "Events", "/events") in views
        assert ("Map", "Map", "/map") in views
    finally:
        viewer.terminate()
        viewer.wait(timeout=30)
        log.close()
