"""Configuration: one validated config per part; the defaults file is rendered from the classes
(shipped in the package, kept in configs/); bad keys and values are named in one line."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import tomllib
import zipfile

import numpy as np
import pytest

from mavframes.checks import CheckConfig
from mavframes.config import (
    DEFAULT_TOML,
    Config,
    ConfigError,
    default_toml,
    from_dict,
    load_config,
)
from mavframes.derive import DeriveConfig
from mavframes.ingest.align import AlignConfig
from mavframes.ingest.link.link import LinkConfig
from mavframes.settings import doc_of, toml_fields
from mavframes.sinks.style import ViewConfig

from support.cli import mavframes
from support.shared import PROJECT_ROOT


def test_default_toml_is_exactly_the_built_in_defaults():
    assert load_config(DEFAULT_TOML) == Config()
    assert load_config(None) == Config()


def test_default_toml_lists_every_key_of_every_part():
    data = tomllib.loads(DEFAULT_TOML.read_text(encoding="utf-8"))
    parts = {"link": LinkConfig, "align": AlignConfig, "derive": DeriveConfig,
             "view": ViewConfig, "checks": CheckConfig}  # fmt: skip
    assert set(data) == set(parts)
    for section, cls in parts.items():
        assert set(data[section]) == {f.name for f in toml_fields(cls)}, section
    # The sections are the parts' own config classes, not copies of them.
    for f in dataclasses.fields(Config):
        assert f.type in (cls.__name__ for cls in parts.values()), f.name


REGENERATE = "python -m mavframes.config --write src/mavframes/default.toml configs/default.toml"


def test_default_toml_reads_back_as_the_defaults():
    assert from_dict(tomllib.loads(default_toml())) == Config()


@pytest.mark.parametrize(
    "path", [PROJECT_ROOT / "src" / "mavframes" / "default.toml", PROJECT_ROOT / "configs" /
             "default.toml"], ids=["package", "configs"],
)  # fmt: skip
def test_the_defaults_files_are_the_rendered_text(path):
    assert path.read_bytes() == default_toml().encode(), f"stale {path}: run {REGENERATE}"


def test_the_package_reads_its_defaults_file():
    assert DEFAULT_TOML.read_text(encoding="utf-8") == default_toml()


def test_every_key_says_what_it_means_above_it():
    lines = default_toml().splitlines()
    for section in dataclasses.fields(Config):
        assert doc_of(section), section.name
        assert f"[{section.name}]" in lines
        for f in toml_fields(type(getattr(Config(), section.name))):
            assert len(doc_of(f)) > 10, f"{section.name}.{f.name}"
            (i,) = [i for i, x in enumerate(lines)
                    if x.startswith((f"{f.name} = ", f"[{section.name}.{f.name}]"))]  # fmt: skip
            assert lines[i - 1].startswith("# "), f"{section.name}.{f.name}"
    # the allowed values come from the field's declaration
    assert "# Allowed: one of auto, WIND, WIND_COV, estimate, none." in lines
    assert "# Allowed: > 0 and <= 50." in lines  # derive.estimate_rate_hz


def test_the_command_prints_and_writes_the_defaults(tmp_path):
    done = subprocess.run([sys.executable, "-m", "mavframes.config"],
                          capture_output=True, text=True, check=True, timeout=60)  # fmt: skip
    assert done.stdout == default_toml() and done.stderr == ""
    out = tmp_path / "a.toml", tmp_path / "b.toml"
    subprocess.run([sys.executable, "-m", "mavframes.config", "--write", *map(str, out)],
                   capture_output=True, check=True, timeout=60)  # fmt: skip
    for path in out:
        assert path.read_bytes() == default_toml().encode()
        assert load_config(path) == Config()


def test_the_wheel_ships_the_defaults(tmp_path):
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
         "-w", str(tmp_path), str(PROJECT_ROOT)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    (wheel,) = tmp_path.glob("mavframes-*.whl")
    with zipfile.ZipFile(wheel) as z:
        shipped = z.read("mavframes/default.toml").decode()
    assert shipped == default_toml()


def test_a_partial_file_keeps_the_other_defaults():
    cfg = from_dict({"derive": {"min_airspeed_mps": 8}, "link": {"stream_rates_hz": {"WIND": 2}}})
    assert cfg.derive.min_airspeed_mps == 8.0 and cfg.align == Config().align
    rates = cfg.link.stream_rates_hz
    assert rates["WIND"] == 2.0 and rates["ATTITUDE"] == Config().link.stream_rates_hz["ATTITUDE"]


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"derve": {}}, "unknown section [derve]"),
        ({"derive": {"min_airspeed": 3}}, "unknown key derive.min_airspeed"),
        ({"link": {"baud": "fast"}}, "link.baud: expected an integer"),
        ({"link": {"passive": 1}}, "link.passive: expected true or false"),
        ({"view": {"air_rgb": [1, 2]}}, "view.air_rgb: expected a list of 3 values"),
        ({"align": {"wind_source": "WINDY"}}, "align.wind_source must be one of"),
        ({"derive": {"airspeed_kind": "IAS"}}, "derive.airspeed_kind must be one of"),
        ({"checks": {"hold_s": "long"}}, "checks.hold_s: expected a number"),
        ({"link": {"heartbeat_hz": 0.0}}, "link.heartbeat_hz must be a finite number > 0"),
        ({"checks": {"hold_s": -1}}, "checks.hold_s must be >= 0, not -1.0"),
        ({"align": {"stale_s": 0}}, "align.stale_s must be > 0, not 0.0"),
        ({"derive": {"estimate_rate_hz": 60}}, "derive.estimate_rate_hz must be > 0 and <= 50"),
        ({"derive": {"estimator": "window"}}, "derive.estimator: retired"),
        ({"view": {"trail_rgb": [0, 0, 256]}}, "view.trail_rgb must be >= 0 and <= 255"),
        ({"link": {"connection": "bogus:1"}}, "[link] bad connection 'bogus:1'"),
        ({"derive": {"chunk_rows": 5}}, "unknown key derive.chunk_rows"),  # not a file setting
    ],
)
def test_bad_settings_are_named(data, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        from_dict(data, "x.toml")


def test_unreadable_files_are_clear(tmp_path):
    with pytest.raises(ConfigError, match="no such configuration file"):
        load_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[derive\nmin = 1")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)


@pytest.mark.parametrize(
    "text",
    ["[link]\nheartbeat_hz = 0.0\n", "[checks]\nhold_s = -1\n", "[derve]\n", "[link\n"],
)
def test_a_bad_file_is_one_line_and_exit_2(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    r = mavframes("info", PROJECT_ROOT / "replay_logs" / "calm.tlog", "--config", path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0], r.stderr
    assert "Traceback" not in r.stderr


def test_info_reports_the_configured_airspeed_kind(tmp_path):
    log = PROJECT_ROOT / "replay_logs" / "calm.tlog"
    assert "VFR_HUD (EAS)" in mavframes("info", log).stdout  # ArduPilot reports EAS
    path = tmp_path / "tas.toml"
    path.write_text('[derive]\nairspeed_kind = "TAS"\n')
    r = mavframes("info", log, "--config", path)
    assert r.returncode == 0 and "VFR_HUD (TAS)" in r.stdout and "(EAS)" not in r.stdout


def test_derive_applies_the_configured_airspeed_kind_over_the_autopilots():
    """align records the autopilot type's kind (ArduPilot: EAS) and reads no setting; derive
    applies ``[derive] airspeed_kind`` and its table's sources say which kind it used."""
    from mavframes.derive import derive
    from mavframes.pipeline import read_log

    log = PROJECT_ROOT / "replay_logs" / "calm.tlog"
    [auto] = read_log(log).vehicles
    assert auto.aligned.sources.airspeed_kind == "EAS"
    aligned = auto.aligned
    tas = derive(aligned, DeriveConfig(airspeed_kind="TAS"))
    assert aligned.sources.airspeed_kind == "EAS"  # the aligned table given is not changed
    assert tas.aligned.sources.airspeed_kind == "TAS"
    np.testing.assert_array_equal(tas.airspeed_reported_tas, aligned.airspeed_reported)
    reported = np.isfinite(aligned.airspeed_reported) & (aligned.airspeed_reported > 5)
    assert np.all(auto.airspeed_reported_tas[reported] > aligned.airspeed_reported[reported])
    [configured] = read_log(log, Config(derive=DeriveConfig(airspeed_kind="TAS"))).vehicles
    np.testing.assert_array_equal(configured.airspeed_reported_tas, tas.airspeed_reported_tas)
    assert configured.aligned.sources == tas.aligned.sources


def test_command_line_overrides_are_validated_by_the_part():
    r = mavframes("info", PROJECT_ROOT / "replay_logs" / "calm.tlog", "--wind-source", "WINDY")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    # the allowed values are the part's own (AlignConfig's wind_source choices)
    assert "--wind-source" in r.stderr and "'WIND_COV', 'estimate', 'none'" in r.stderr
