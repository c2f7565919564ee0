"""Configuration: the shipped file mirrors the defaults; bad keys and values are named."""

from __future__ import annotations

import dataclasses

import pytest

from mavframes.config import Config, ConfigError, from_dict, load_config
from mavframes.ingest.link import LinkConfig

from support.shared import PROJECT_ROOT


def test_default_toml_is_exactly_the_built_in_defaults():
    assert load_config(PROJECT_ROOT / "configs" / "default.toml") == Config()
    assert load_config(None) == Config()


def test_link_section_defaults_are_the_links_own():
    link = LinkConfig("udpin:127.0.0.1:14550")
    for f in dataclasses.fields(Config().link):
        if f.name != "connection":
            assert getattr(Config().link, f.name) == getattr(link, f.name), f.name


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
