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

A file may give any subset of the keys; the rest keep their defaults. The built-in defaults,
with what each key means and allows, are :func:`default_toml`, rendered from the classes (each
field's :func:`~mavframes.settings.setting` ``doc``); ``python -m mavframes.config`` prints it,
``--write FILE...`` writes it. The package ships it as ``default.toml`` (:data:`DEFAULT_TOML`)
and the repository keeps it as ``configs/default.toml``; tests hold both to the text. An unknown
section or key, a value of the wrong type or outside its allowed range is a one-line
:class:`ConfigError` that names the file, the key and what is allowed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
import sys
import textwrap
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, get_type_hints

from mavframes.checks import CheckConfig
from mavframes.derive import AIRSPEED_KINDS, DeriveConfig
from mavframes.ingest.align import WIND_SOURCE_CHOICES, AlignConfig
from mavframes.ingest.link.link import LinkConfig
from mavframes.settings import ConfigError, allowed, doc_of, setting, toml_fields
from mavframes.sinks.style import ViewConfig

__all__ = [
    "AIRSPEED_KINDS",
    "DEFAULT_TOML",
    "WIND_SOURCE_CHOICES",
    "Config",
    "ConfigError",
    "default_toml",
    "from_dict",
    "load_config",
]

#: The defaults as a settings file, shipped in the package (``mavframes/default.toml``).
DEFAULT_TOML = resources.files("mavframes").joinpath("default.toml")


@dataclass(frozen=True)
class Config:
    """Every setting of mavframes: one section per part."""

    link: LinkConfig = setting(
        default_factory=LinkConfig,
        doc="How `mavframes live` connects and behaves as a ground station.",
    )
    align: AlignConfig = setting(
        default_factory=AlignConfig, doc="Resampling the inputs onto the attitude samples."
    )
    derive: DeriveConfig = setting(
        default_factory=DeriveConfig,
        doc="Thresholds of the derived quantities, the airspeed kind and the wind filter.",
    )
    view: ViewConfig = setting(
        default_factory=ViewConfig, doc="The Rerun scene, and how steadily it moves live."
    )
    checks: CheckConfig = setting(
        default_factory=CheckConfig,
        doc="The cross-checks' flags (a condition must hold for hold_s to raise its flag).",
    )


_HEADER = """\
mavframes settings: the built-in defaults, with what each key means and allows. Every key is
optional in a file given with --config: the ones left out keep these values. An unknown section
or key, or a value of the wrong type or outside its range, is an error that names it. Each
section is one part's own settings (mavframes/config.py). Generated from the config classes,
where each key is declared with its meaning: edit those, then run `python -m mavframes.config
--write src/mavframes/default.toml configs/default.toml`."""

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _comment(text: str) -> list[str]:
    return textwrap.wrap(text, width=98, initial_indent="# ", subsequent_indent="# ")


def _value(value: Any) -> str:
    """A value as TOML."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string: the same escapes
    if isinstance(value, tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    raise TypeError(f"no TOML form for {value!r}")  # pragma: no cover


def _key(name: str) -> str:
    return name if _BARE_KEY.match(name) else json.dumps(name)


def _field_doc(f: dataclasses.Field) -> list[str]:
    rule = allowed(f)
    return _comment(doc_of(f)) + ([] if rule == "any value" else [f"# Allowed: {rule}."])


def default_toml() -> str:
    """The built-in defaults as a settings file: every section and key of :class:`Config`, each
    with what it means (and allows) as a comment above it. Reading it gives ``Config()``."""
    defaults = Config()
    lines = _comment(_HEADER.replace("\n", " "))
    for section in dataclasses.fields(Config):
        part = getattr(defaults, section.name)
        fields = toml_fields(type(part))
        tables = [f for f in fields if isinstance(getattr(part, f.name), Mapping)]
        lines += ["", "", *_comment(doc_of(section)), f"[{section.name}]"]
        for f in (f for f in fields if f not in tables):
            lines += ["", *_field_doc(f), f"{f.name} = {_value(getattr(part, f.name))}"]
        for f in tables:
            lines += ["", *_field_doc(f), f"[{section.name}.{f.name}]"]
            lines += [f"{_key(k)} = {_value(v)}" for k, v in getattr(part, f.name).items()]
    return "\n".join(lines) + "\n"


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


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mavframes.config``: print the defaults, or ``--write`` them to files."""
    parser = argparse.ArgumentParser(
        prog="python -m mavframes.config",
        description="The built-in settings as a commented TOML file (default.toml).",
    )
    parser.add_argument(
        "--write",
        nargs="+",
        metavar="FILE",
        help="write the defaults to these files (e.g. src/mavframes/default.toml"
        " configs/default.toml) instead of printing them",
    )
    args = parser.parse_args(argv)
    text = default_toml()
    if not args.write:
        sys.stdout.write(text)
        return 0
    for name in args.write:
        Path(name).write_text(text, encoding="utf-8", newline="\n")
        print(f"wrote {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
