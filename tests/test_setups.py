"""The setups in configs/: each is a real settings file that changes exactly the keys its
header names (``# changes: section.key, ...``), read by the real loader."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest

from mavframes.config import Config, load_config
from mavframes.settings import toml_fields

from support.cli import mavframes
from support.shared import PROJECT_ROOT

CONFIGS = PROJECT_ROOT / "configs"
SETUPS = (
    "arduplane-airspeed.toml",
    "arduplane-no-airspeed.toml",
    "px4-fixed-wing.toml",
    "lossy-radio.toml",
    "fleet-batch.toml",
)


def flat(cfg: Config) -> dict[str, Any]:
    """Every file setting of ``cfg`` by its dotted name (a table's entries one by one)."""
    out: dict[str, Any] = {}
    for section in dataclasses.fields(Config):
        part = getattr(cfg, section.name)
        for f in toml_fields(type(part)):
            value = getattr(part, f.name)
            if isinstance(value, Mapping):
                out.update({f"{section.name}.{f.name}.{k}": v for k, v in value.items()})
            else:
                out[f"{section.name}.{f.name}"] = value
    return out


def changes(path: Path) -> set[str]:
    """The keys a setup's header says it changes."""
    (line,) = [x for x in path.read_text(encoding="utf-8").splitlines()
               if x.startswith("# changes:")]  # fmt: skip
    return {key.strip() for key in line.removeprefix("# changes:").split(",") if key.strip()}


def test_configs_holds_the_defaults_and_the_setups():
    assert sorted(p.name for p in CONFIGS.glob("*.toml")) == sorted(SETUPS + ("default.toml",))


def test_the_diff_sees_a_single_changed_entry(tmp_path):
    """What the setups are held to can fail: one changed stream rate is one key."""
    path = tmp_path / "one.toml"
    path.write_text("[link.stream_rates_hz]\nWIND = 1.0\n[checks]\nhold_s = 5.0\n")
    base, cfg = flat(Config()), flat(load_config(path))
    assert {k for k in base if cfg[k] != base[k]} == {"link.stream_rates_hz.WIND"}


@pytest.mark.parametrize("name", SETUPS)
def test_a_setup_changes_exactly_the_keys_it_names(name):
    path = CONFIGS / name
    named = changes(path)
    base, cfg = flat(Config()), flat(load_config(path))
    assert named <= set(base), f"{name} names keys that do not exist: {named - set(base)}"
    assert {k for k in base if cfg[k] != base[k]} == named
    text = path.read_text(encoding="utf-8")
    assert text.startswith("# ") and f"--config configs/{name}" in text  # says what it is for


@pytest.mark.parametrize("name", SETUPS)
def test_a_setup_runs(name):
    r = mavframes("info", PROJECT_ROOT / "replay_logs" / "calm.tlog", "--config", CONFIGS / name)
    assert r.returncode == 0, r.stderr
