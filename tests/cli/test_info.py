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


def _strict_json(r) -> dict:
    """The JSON a command printed as it exited 0, refusing NaN and infinities."""

    def refuse(token: str):
        raise ValueError(f"{token} in the JSON")

    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout, parse_constant=refuse)


def _sim_bin(path, gps: bool, duration_s: float = 300.0, boot_offset_s: float = 90.0):
    """A simulated flight's .bin; without GPS records it has no wall clock."""
    from mavframes.sim import SimConfig
    from mavframes.sim.dataflash import write_bin

    config = SimConfig(duration_s=duration_s, boot_offset_s=boot_offset_s)
    write_bin(path, config=config, rates_hz=None if gps else {"GPS": 0})
    return path


@pytest.fixture(scope="module")
def bin_without_gps_time(tmp_path_factory):
    return _sim_bin(tmp_path_factory.mktemp("nogps") / "nogps.bin", gps=False)


NAN_LOGS = ["real_plane_bench_dronekit2014.tlog", "real_plane_bench_rbunge.tlog",
            "real_sub_badframes.tlog"]  # fmt: skip


def _nan_log(name, shared_tlog, bin_without_gps_time):
    return bin_without_gps_time if name == "bin without GPS time" else shared_tlog(name)


@pytest.mark.parametrize("name", [*NAN_LOGS, "bin without GPS time"])
def test_info_json_has_null_for_undefined_numbers(name, shared_tlog, bin_without_gps_time):
    """Undefined numbers are null in the JSON (NaN is refused), with the reason where the text
    gives one."""
    doc = _strict_json(
        mavframes("info", _nan_log(name, shared_tlog, bin_without_gps_time), "--json")
    )
    doc = doc["logs"][0]
    if name in NAN_LOGS:  # bench and submarine logs: no position fix, so no height
        (v,) = doc["story"]["vehicles"]
        assert v["max_height_m"] is None and v["why_null"] == {"max_height_m": "no position fix"}
    else:
        assert doc["clock"]["name"] == "boot" and doc["t_first_unix_s"] is None
        assert doc["why_null"]["t_first_unix_s"] == "no GPS time in the log"
        assert doc["story"]["why_null"] == {"start_utc": "no wall clock"}
        assert [m["t_s"] for m in doc["story"]["modes"]] == [0.0]


@pytest.mark.parametrize("name", [*NAN_LOGS, "bin without GPS time"])
def test_info_never_prints_nan(name, shared_tlog, bin_without_gps_time):
    """Without a wall clock the times are on the boot clock; without a fix the height is
    unknown, and says why."""
    r = mavframes("info", _nan_log(name, shared_tlog, bin_without_gps_time), env={"COLUMNS": "200"})
    assert r.returncode == 0, r.stderr
    assert not re.search(r"\bnan\b", r.stdout, re.IGNORECASE), r.stdout
    if name in NAN_LOGS:
        assert "height unknown (no position fix)" in r.stdout
    else:
        assert "on the boot clock (no GPS time in the log)" in r.stdout
        assert "modes: AUTO at 0 s" in r.stdout and "ARMED at 0 s" in r.stdout


def test_one_clock_per_report_worked_by_hand(tmp_path):
    """The simulated flight starts at boot_offset_s = 500 s on the boot clock; its first record
    is there, so a time t on the boot clock is t - 500 s from the log's start. With GPS the
    wall clock is the boot clock plus a constant, so the same flight reads the same on both."""
    with_gps = _sim_bin(tmp_path / "gps.bin", gps=True, boot_offset_s=500.0)
    without = _sim_bin(tmp_path / "nogps.bin", gps=False, boot_offset_s=500.0)
    docs = {}
    for path in (with_gps, without):
        docs[path] = doc = _strict_json(mavframes("info", path, "--json"))["logs"][0]
        text = mavframes("info", path, "--all-flags", env={"COLUMNS": "200"}).stdout
        (v,) = doc["vehicles"]
        assert v["flags"], "the tour's straight legs make the wind estimate coast"
        for f in v["flags"]:
            # the flag's own timeline is the boot clock: 500 s at the log's start
            assert f["start_s"] == pytest.approx(f["t_start_s"] - 500.0, abs=1e-6)
            assert f["stop_s"] == pytest.approx(f["t_stop_s"] - 500.0, abs=1e-6)
            assert 0.0 <= f["start_s"] < f["stop_s"] <= doc["duration_s"]
            assert f"{f['kind']} {f['start_s']:.1f}-{f['stop_s']:.1f} s" in text
    gps, boot = docs[with_gps], docs[without]
    assert gps["clock"]["name"] == "log" and boot["clock"]["name"] == "boot"
    assert boot["clock"]["t_first_s"] == pytest.approx(500.0)
    text = mavframes("info", without).stdout
    assert "duration 300.0 s on the boot clock (no GPS time in the log)" in text
    assert "times in s from the log's start, 500.0 s after boot" in text
    spans = [[(f["start_s"], f["stop_s"]) for f in d["vehicles"][0]["flags"]] for d in (gps, boot)]
    np.testing.assert_allclose(spans[0], spans[1], atol=1e-6)
    (a,), (b,) = gps["story"]["vehicles"], boot["story"]["vehicles"]
    assert b["airborne_s"] == pytest.approx(a["airborne_s"]) and a["airborne_s"] > 290.0


def test_info_json_carries_what_info_prints(shared_tlog):
    path = shared_tlog("ap_plane47_sitl_wind8_from270.tlog")
    doc = _strict_json(mavframes("info", path, "--json"))["logs"][0]
    text = mavframes("info", path, env={"COLUMNS": "250"}).stdout
    (v,) = doc["vehicles"]
    cal = v["airspeed_calibration"]
    assert f"airspeed scale k = {cal['scale_k']:.4f} +- {cal['scale_k_sigma']:.4f}" in text
    assert cal["text"] in text
    r = v["residuals"]
    for name, key in (("alpha - AOA", "alpha_minus_aoa_deg"), ("beta - SSA", "beta_minus_ssa_deg")):
        x = r[key]
        assert x["samples"] > 1000
        assert f"{name}: median {x['median_abs_deg']:.2f} deg, 95% {x['p95_abs_deg']:.2f}" in text
    x = r["airspeed_minus_tas_mps"]
    assert f"|V_g - V_w| - TAS: median {x['median_mps']:+.2f} m/s" in text
    rows = {ln.split("│")[1].strip(): ln for ln in text.splitlines() if ln.count("│") == 4}
    assert len(v["sources"]) == 10
    for s in v["sources"]:
        row = rows[s["quantity"]]
        assert s["source"] in row and f"{100 * s['defined_fraction']:.0f}%" in row
    assert doc["rates_hz"]["ATTITUDE"] == pytest.approx(
        doc["records"]["ATTITUDE"] / doc["duration_s"]
    )
    assert re.search(
        rf"ATTITUDE\W+{doc['records']['ATTITUDE']}\W+{doc['rates_hz']['ATTITUDE']:.2f}", text
    )
    assert doc["senders"] == [
        {"sysid": 1, "compid": 1, "type": "FIXED_WING", "autopilot": "ARDUPILOTMEGA",
         "role": "vehicle"}
    ]  # fmt: skip


def test_repeated_flags_are_one_line_per_kind(tmp_path):
    path = tmp_path / "sim.bin"
    r = mavframes("simulate", "--bin", path, "--duration", "600")
    assert r.returncode == 0, r.stderr
    doc = _strict_json(mavframes("info", path, "--json"))["logs"][0]
    (v,) = doc["vehicles"]
    coast = [f for f in v["flags"] if f["kind"] == "WIND_COASTING"]
    assert len(coast) == 4  # one per straight leg of the tour
    kinds = v["flag_kinds"]["WIND_COASTING"]
    assert kinds["count"] == 4
    assert kinds["total_s"] == pytest.approx(sum(f["duration_s"] for f in coast))
    assert (kinds["first_start_s"], kinds["last_stop_s"]) == (
        coast[0]["start_s"],
        coast[-1]["stop_s"],
    )
    text = mavframes("info", path).stdout
    (line,) = [ln for ln in text.splitlines() if "WIND_COASTING" in ln]
    assert (
        f"WIND_COASTING 4 times, {kinds['total_s']:.1f} s in all,"
        f" first {coast[0]['start_s']:.1f}-{coast[0]['stop_s']:.1f} s,"
        f" last {coast[-1]['start_s']:.1f}-{coast[-1]['stop_s']:.1f} s"
    ) in line
    assert "--all-flags" in text
    every = mavframes("info", path, "--all-flags", env={"COLUMNS": "200"}).stdout
    assert every.count("WIND_COASTING") == 4 and "--all-flags lists" not in every
