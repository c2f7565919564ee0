"""``info``: the senders, the sources, the message counts, the flight's story and the damage per
sender of logs of every format, as text and JSON, without loading the heavy modules."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from mavframes.ingest.dialect import layouts
from mavframes.ingest.logs.tlog import decode_tlog

from support.cli import json_of, mavframes, shared_file_log
from support.modes import mode_log, three_modes
from support.shared import PLANE47_WIND_BIN


def _count(out: str, name: str) -> int:
    """The count in the row of ``name`` of info's messages table (``│ ATT │ 15863 │ ...``)."""
    rows = (re.match(rf"^\W*{name}\W+(\d+)\W", ln) for ln in out.splitlines())
    return int(next(m for m in rows if m).group(1))


def test_info_on_a_submarine_with_corrupt_frames(shared_tlog):
    path = shared_tlog("real_sub_badframes.tlog")
    r = mavframes("info", path, env={"COLUMNS": "200"})
    assert r.returncode == 0, r.stderr
    stats = decode_tlog(path).stats
    assert f"{stats.bad_crc} bad CRC" in r.stdout and stats.bad_crc > 1000
    assert "SUBMARINE does not fly" in r.stdout
    assert "ground station (ignored)" in r.stdout  # its GCS's own traffic
    assert "ATTITUDE" in r.stdout and "VFR_HUD" in r.stdout


def test_info_names_the_sources_of_a_plane(shared_tlog):
    r = mavframes("info", shared_tlog("ap_plane47_sitl_wind8_from270.tlog"), env={"COLUMNS": "200"})
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "FIXED_WING" in out and "ARDUPILOTMEGA" in out
    assert "VFR_HUD (EAS)" in out and "SCALED_PRESSURE density" in out
    assert "AOA_SSA" in out and "alpha - AOA" in out
    assert "estimated wind vs the autopilot's" in out


@pytest.mark.parametrize(
    ("fmt", "which", "kind", "counts", "said"),
    [
        pytest.param(
            "bin", PLANE47_WIND_BIN, ("dataflash", "FIXED_WING"),
            (("ATT", 15_863), ("XKF1", 31_726), ("SIM2", 31_725), ("GPS", 3_172)),
            "WIND_COV 100%", id="bin",
        ),
        pytest.param(
            "ulg", "", ("ulog", "PX4"),
            (("vehicle_attitude", 1298), ("vehicle_local_position", 636)),
            "LOW_AIRSPEED 100%",  # a bench log: never flying
            id="ulg",
        ),
    ],
)  # fmt: skip
def test_info_shows_the_counts_of_what_it_read(fmt, which, kind, counts, said):
    r = mavframes("info", shared_file_log(fmt, which))
    assert r.returncode == 0, r.stderr
    assert all(word in r.stdout for word in kind), r.stdout
    for name, n in counts:
        assert _count(r.stdout, name) == n, name
    assert said in r.stdout


def test_a_bin_without_attitude_is_one_clear_error(tmp_path):
    head = shared_file_log("bin").read_bytes()[:4000]  # the formats only
    p = tmp_path / "formats.bin"
    p.write_bytes(head)
    r = mavframes("info", p)
    assert r.returncode == 2
    assert "without ATT" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_info_tells_the_flights_story(tmp_path):
    path = mode_log(tmp_path / "story.tlog", three_modes)
    r = mavframes("info", path, env={"COLUMNS": "200"})
    assert r.returncode == 0, r.stderr
    assert "start 2023-11-14 22:13:20 UTC, firmware ArduPlane 4.5.7 (1b2c3d4e)" in r.stdout
    assert "modes: MANUAL at 0 s, AUTO at 20 s, RTL at 45 s" in r.stdout
    assert "arming: ARMED at 10 s" in r.stdout
    story = json_of(mavframes("info", path, "--json"))["logs"][0]["story"]
    (v,) = story["vehicles"]
    # climbing 0.4 m/s from 0 m: above 3 m from t = 7.5 s (the first fix above: 7.6 s) to 59.9 s
    assert v["airborne_s"] == pytest.approx(59.9 - 7.6, abs=1e-6)
    # 50e-7 deg of latitude per 0.1 s: 0.55597 m per step
    step_m = np.deg2rad(50e-7) * 6_378_137.0
    assert v["distance_m"] == pytest.approx(step_m * 523, rel=1e-6)
    assert [m["text"] for m in story["modes"]] == ["MANUAL", "AUTO", "RTL"]


def test_info_damage_per_sender_of_the_copter_log(shared_tlog):
    path = shared_tlog("real_copter_dronekit_flight.tlog")
    doc = json_of(mavframes("info", path, "--json"))["logs"][0]
    dmg = doc["damage"]["damaged"]
    assert sum(d["count"] for d in dmg) == 1314
    assert {(d["kind"], d["sysid"], d["record"]) for d in dmg} == {
        ("bad_crc", 255, layouts()[142].name)
    }
    seq = {(s["sysid"], s["compid"]): s for s in doc["damage"]["sequence"]}
    assert seq[(255, 0)]["lost"] == 1314  # every damaged frame of the GCS is a lost sequence number
    text = mavframes("info", path, env={"COLUMNS": "200"}).stdout
    assert "Damaged records" in text and "Sequence loss per sender" in text
    assert "1314" in text


def test_info_of_several_logs_and_formats(tmp_path, sim_log, shared_tlog):
    a, _ = sim_log
    b = shared_tlog("real_sub_small.tlog")
    docs = json_of(mavframes("info", a, b, "--json"))["logs"]
    assert [d["path"] for d in docs] == [str(a), str(b)]
    assert all(d["format"] == "tlog" for d in docs)
    text = mavframes("info", a, b).stdout
    assert text.index("flight.tlog") < text.index("real_sub_small.tlog")


def test_info_imports_none_of_the_heavy_modules(sim_log):
    """``info`` loads neither Rerun, pyarrow, typer's pydantic path, pyulog, the simulator, the
    live loop nor the fleet batches (``INFO_DOES_NOT_IMPORT``): counted in a fresh interpreter,
    not timed. The same run's output is a real report."""
    from mavframes.cli import INFO_DOES_NOT_IMPORT

    assert {"rerun", "pyarrow", "pydantic", "mavframes.sim"} <= set(INFO_DOES_NOT_IMPORT)
    path, _ = sim_log
    code = (
        "import json, sys\n"
        "from mavframes.cli import INFO_DOES_NOT_IMPORT, main\n"
        "try:\n"
        f"    main(['info', {str(path)!r}])\n"
        "except SystemExit as e:\n"
        "    assert e.code in (0, None), e.code\n"
        "heavy = sorted(m for m in sys.modules if any(m == h or m.startswith(h + '.')"
        " for h in INFO_DOES_NOT_IMPORT))\n"
        "print(json.dumps(heavy), file=sys.stderr)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    heavy = json.loads(r.stderr.strip().splitlines()[-1])
    import typer

    assert heavy == [], (
        f"info imported {heavy} with typer {typer.__version__} (pyproject.toml pins typer <0.29,"
        " whose parameters need no pydantic: reinstall with pip install -e .)"
    )
    assert "Senders (HEARTBEAT)" in r.stdout and "flight.tlog" in r.stdout
