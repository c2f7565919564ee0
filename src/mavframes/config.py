"""Configuration: typed defaults, read from a TOML file (``configs/default.toml`` mirrors them).

A file may give any subset of the keys; the rest keep their defaults. An unknown section or key,
or a value of the wrong type, is an error that names it (:class:`ConfigError`).
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, get_type_hints

from mavframes import frames
from mavframes.checks import CheckConfig
from mavframes.ingest.link_requests import DEFAULT_STREAM_RATES_HZ
from mavframes.sinks.style import SceneStyle


class ConfigError(ValueError):
    """A configuration file that cannot be used; the message names the file and the key."""


def _default_rates() -> dict[str, float]:
    return dict(DEFAULT_STREAM_RATES_HZ)


@dataclass(frozen=True)
class LinkSection:
    """How ``live`` connects and behaves as a ground station."""

    connection: str = "udpin:0.0.0.0:14550"
    baud: int = 57600
    dialect: str = "ardupilotmega"
    mavlink2: bool = True
    passive: bool = False
    source_system: int = 255
    source_component: int = 190
    heartbeat_hz: float = 1.0
    reconnect_initial_s: float = 0.5
    reconnect_max_s: float = 10.0
    silence_gap_s: float = 3.0
    request_retry_s: float = 5.0
    #: Message name -> requested rate [Hz]; 0 leaves that message alone.
    stream_rates_hz: dict[str, float] = field(default_factory=_default_rates)


@dataclass(frozen=True)
class AlignSection:
    """Time alignment of the inputs onto the attitude samples."""

    stale_s: float = 1.0
    #: auto | WIND | WIND_COV | estimate | none
    wind_source: str = "auto"
    #: Live: attitude samples ready within this long [s] are aligned and derived together (each
    #: is still logged on its own); 0 handles every sample alone, at more CPU.
    live_batch_s: float = 0.2


@dataclass(frozen=True)
class DeriveSection:
    """Thresholds of the derived quantities."""

    min_airspeed_mps: float = frames.MIN_AIRSPEED_MPS
    min_groundspeed_mps: float = frames.MIN_GROUNDSPEED_MPS
    #: What VFR_HUD.airspeed is: auto (from the autopilot type) | EAS | CAS | TAS
    airspeed_kind: str = "auto"
    #: The wind estimator: filter (recursive, smoothed in replay; the default) | window (the
    #: sliding least-squares fit of earlier versions, whose settings follow).
    estimator: str = "filter"
    #: The filter: its rate [Hz] and how fast it lets the wind wander [m/s per sqrt(s)].
    estimate_rate_hz: float = 2.0
    estimate_wind_walk_mps_per_sqrt_s: float = 0.2
    #: The window estimator: window length, the trim angle of attack it assumes, and the heading
    #: spread it needs before it trusts its fit (below it: the heading approximation).
    estimate_window_s: float = 60.0
    estimate_trim_alpha_deg: float = 3.0
    estimate_min_heading_spread_deg: float = 180.0
    #: How long a well-posed fit is held on straight legs after a turn [s].
    estimate_hold_s: float = 300.0


@dataclass(frozen=True)
class ViewSection(SceneStyle):
    """How the Rerun scene looks (sizes [m], colours RGB), and how steadily it moves live."""

    #: Live: each sample is shown this long [s] after it arrived, one at a time, so the scene
    #: moves smoothly although samples are derived in batches; 0 shows each batch at once.
    live_delay_s: float = 0.35


@dataclass(frozen=True)
class Config:
    """Every setting of mavframes."""

    link: LinkSection = field(default_factory=LinkSection)
    align: AlignSection = field(default_factory=AlignSection)
    derive: DeriveSection = field(default_factory=DeriveSection)
    view: ViewSection = field(default_factory=ViewSection)
    checks: CheckConfig = field(default_factory=CheckConfig)


WIND_SOURCE_CHOICES = ("auto", "WIND", "WIND_COV", "estimate", "none")
AIRSPEED_KINDS = ("auto", "EAS", "CAS", "TAS")
ESTIMATORS = ("filter", "window")


def _coerce(value: Any, typ: Any, where: str) -> Any:
    origin = getattr(typ, "__origin__", None)
    if typ is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if typ is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if typ is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if typ is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, list) or len(value) != len(typ.__args__):
            raise ConfigError(f"{where}: expected a list of {len(typ.__args__)} values")
        return tuple(_coerce(v, t, where) for v, t in zip(value, typ.__args__, strict=True))
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a table")
        kt, vt = typ.__args__
        return {_coerce(k, kt, where): _coerce(v, vt, f"{where}.{k}") for k, v in value.items()}
    raise ConfigError(f"{where}: unsupported setting type {typ!r}")  # pragma: no cover


def _section(cls: type, data: dict[str, Any], source: str, name: str) -> Any:
    hints = get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(
            f"{source}: unknown key {name}.{unknown[0]} (known in [{name}]: "
            f"{', '.join(sorted(names))})"
        )
    kwargs = {k: _coerce(v, hints[k], f"{source}: {name}.{k}") for k, v in data.items()}
    if cls is LinkSection and "stream_rates_hz" in kwargs:
        kwargs["stream_rates_hz"] = {**_default_rates(), **kwargs["stream_rates_hz"]}
    return cls(**kwargs)


def from_dict(data: dict[str, Any], source: str = "<config>") -> Config:
    """Build a :class:`Config` from a parsed TOML document, validating every key."""
    hints = get_type_hints(Config)
    sections = set(hints)
    unknown = sorted(set(data) - set(sections))
    if unknown:
        raise ConfigError(
            f"{source}: unknown section [{unknown[0]}] (known: {', '.join(sorted(sections))})"
        )
    kwargs = {}
    for name, value in data.items():
        if not isinstance(value, dict):
            raise ConfigError(f"{source}: [{name}] must be a table")
        kwargs[name] = _section(hints[name], value, source, name)
    cfg = Config(**kwargs)
    if cfg.align.wind_source not in WIND_SOURCE_CHOICES:
        raise ConfigError(
            f"{source}: align.wind_source must be one of {', '.join(WIND_SOURCE_CHOICES)}"
        )
    if cfg.derive.estimator not in ESTIMATORS:
        raise ConfigError(f"{source}: derive.estimator must be one of {', '.join(ESTIMATORS)}")
    if cfg.derive.airspeed_kind not in AIRSPEED_KINDS:
        raise ConfigError(
            f"{source}: derive.airspeed_kind must be one of {', '.join(AIRSPEED_KINDS)}"
        )
    return cfg


def load_config(path: str | Path | None = None) -> Config:
    """Read a TOML configuration file; ``None`` gives the built-in defaults."""
    if path is None:
        return Config()
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such configuration file") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML ({e})") from None
    return from_dict(data, str(path))
