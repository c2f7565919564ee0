"""The settings file: one section per part, each the part's own validated config.

=========  ==========================================  =====================================
section    config class                                 defined in
=========  ==========================================  =====================================
[link]     :class:`~mavframes.ingest.link.link.LinkConfig`    ``ingest/link/link.py`` (``live``)
[align]    :class:`~mavframes.ingest.align.AlignConfig`  ``ingest/align.py``
[derive]   :class:`~mavframes.derive.DeriveConfig`       ``derive.py``
[view]     :class:`~mavframes.sinks.style.ViewConfig`    ``sinks/style.py``
[checks]   :class:`~mavframes.checks.CheckConfig`        ``checks.py``
=========  ==========================================  =====================================

A file may give any subset of the keys; the rest keep their defaults. The built-in defaults are
listed, with what each key means, in the ``default.toml`` shipped inside the package
(:data:`DEFAULT_TOML`; a test checks it against the classes). An unknown section or key, a value
of the wrong type or outside its allowed range is a one-line :class:`ConfigError` that names the
file, the key and what is allowed.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, get_type_hints

from mavframes.checks import CheckConfig
from mavframes.derive import AIRSPEED_KINDS, DeriveConfig
from mavframes.ingest.align import WIND_SOURCE_CHOICES, AlignConfig
from mavframes.ingest.link.link import LinkConfig
from mavframes.settings import ConfigError, toml_fields
from mavframes.sinks.style import ViewConfig

__all__ = [
    "AIRSPEED_KINDS",
    "DEFAULT_TOML",
    "WIND_SOURCE_CHOICES",
    "Config",
    "ConfigError",
    "from_dict",
    "load_config",
]

#: The defaults as a settings file, shipped in the package (``mavframes/default.toml``).
DEFAULT_TOML = resources.files("mavframes").joinpath("default.toml")


@dataclass(frozen=True)
class Config:
    """Every setting of mavframes: one section per part."""

    link: LinkConfig = field(default_factory=LinkConfig)
    align: AlignConfig = field(default_factory=AlignConfig)
    derive: DeriveConfig = field(default_factory=DeriveConfig)
    view: ViewConfig = field(default_factory=ViewConfig)
    checks: CheckConfig = field(default_factory=CheckConfig)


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
    if origin in (dict, Mapping):
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a table")
        kt, vt = typ.__args__
        return {_coerce(k, kt, where): _coerce(v, vt, f"{where}.{k}") for k, v in value.items()}
    raise ConfigError(f"{where}: unsupported setting type {typ!r}")  # pragma: no cover


#: Keys of earlier versions that are no longer read, and why: a file that still gives one is
#: told so (instead of "unknown key").
RETIRED_KEYS: dict[tuple[str, str], str] = {
    ("derive", key): "the sliding-window wind estimator was retired; the wind filter is the only"
    " estimator (delete the key)"
    for key in (
        "estimator",
        "estimate_window_s",
        "estimate_trim_alpha_deg",
        "estimate_min_heading_spread_deg",
        "estimate_hold_s",
    )
}


def _section(cls: type, default: Any, data: dict[str, Any], source: str, name: str) -> Any:
    hints = get_type_hints(cls)
    names = {f.name for f in toml_fields(cls)}
    for key in sorted(data):
        if (name, key) in RETIRED_KEYS:
            raise ConfigError(f"{source}: {name}.{key}: retired: {RETIRED_KEYS[(name, key)]}")
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(
            f"{source}: unknown key {name}.{unknown[0]} (known in [{name}]: "
            f"{', '.join(sorted(names))})"
        )
    kwargs = {k: _coerce(v, hints[k], f"{source}: {name}.{k}") for k, v in data.items()}
    if isinstance(default, LinkConfig) and "stream_rates_hz" in kwargs:
        kwargs["stream_rates_hz"] = {**default.stream_rates_hz, **kwargs["stream_rates_hz"]}
    try:
        return dataclasses.replace(default, **kwargs)
    except ValueError as e:  # the part's own validation (ConfigError is one)
        message = str(e)
        key = message.split(" ", 1)[0]
        where = f"{name}.{message}" if key in names else f"[{name}] {message}"
        raise ConfigError(f"{source}: {where}") from None


def from_dict(data: dict[str, Any], source: str = "<config>") -> Config:
    """Build a :class:`Config` from a parsed TOML document, validating every key."""
    defaults = Config()
    sections = {f.name: f for f in dataclasses.fields(Config)}
    unknown = sorted(set(data) - set(sections))
    if unknown:
        raise ConfigError(
            f"{source}: unknown section [{unknown[0]}] (known: {', '.join(sorted(sections))})"
        )
    kwargs = {}
    hints = get_type_hints(Config)
    for name, value in data.items():
        if not isinstance(value, dict):
            raise ConfigError(f"{source}: [{name}] must be a table")
        kwargs[name] = _section(hints[name], getattr(defaults, name), value, source, name)
    return dataclasses.replace(defaults, **kwargs)


def load_config(path: str | Path | None = None) -> Config:
    """Read a TOML settings file; ``None`` gives the built-in defaults."""
    if path is None:
        return Config()
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such configuration file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, not a configuration file") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML ({e})") from None
    return from_dict(data, str(path))
