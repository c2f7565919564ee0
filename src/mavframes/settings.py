"""Declared settings: each part's config dataclass says, per field, what values it allows.

A part defines its own frozen dataclass next to its code (``AlignConfig`` in
:mod:`mavframes.ingest.align`, ``DeriveConfig`` in :mod:`mavframes.derive`, ``CheckConfig`` in
:mod:`mavframes.checks`, ``ViewConfig`` in :mod:`mavframes.sinks.style`, ``LinkConfig`` in
:mod:`mavframes.ingest.link.link`) with :func:`setting` fields and calls :func:`validate` in its
``__post_init__``; :mod:`mavframes.config` composes them into the file's sections. One check,
one message: ``"hold_s must be >= 0, not -1.0"``; the file reader adds the file and section.
Fields declared ``toml=False`` are run-time settings, not read from files. Each file setting
says what it means (``doc``): the defaults file is rendered from these
(:func:`mavframes.config.default_toml`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

from mavframes.errors import UserError


class ConfigError(UserError, ValueError):
    """A setting that cannot be used; the message names the key and what is allowed."""


def setting(
    default: Any = dataclasses.MISSING,
    *,
    default_factory: Any = dataclasses.MISSING,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    choices: Sequence[str] | None = None,
    toml: bool = True,
    doc: str = "",
) -> Any:
    """A dataclass field with its allowed values (bounds on a number, or a set of strings) and
    what it means (``doc``, one or two sentences, units in brackets)."""
    meta = {"gt": gt, "ge": ge, "lt": lt, "le": le, "choices": choices, "toml": toml, "doc": doc}
    return dataclasses.field(default=default, default_factory=default_factory, metadata=meta)


def allowed(f: dataclasses.Field) -> str:
    """What a field allows, in words: ``"> 0"``, ``"0 .. 360"``, ``"one of auto, EAS"``."""
    m = f.metadata or {}
    if m.get("choices"):
        return "one of " + ", ".join(m["choices"])
    low = f"> {m['gt']:g}" if m.get("gt") is not None else (
        f">= {m['ge']:g}" if m.get("ge") is not None else None
    )  # fmt: skip
    high = f"< {m['lt']:g}" if m.get("lt") is not None else (
        f"<= {m['le']:g}" if m.get("le") is not None else None
    )  # fmt: skip
    return " and ".join(x for x in (low, high) if x) or "any value"


def _ok(value: Any, m: dict) -> bool:
    if m.get("choices"):
        return value in m["choices"]
    if all(m.get(k) is None for k in ("gt", "ge", "lt", "le")):
        return True
    values = value if isinstance(value, tuple) else (value,)
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            return False
        if m.get("gt") is not None and not v > m["gt"]:
            return False
        if m.get("ge") is not None and not v >= m["ge"]:
            return False
        if m.get("lt") is not None and not v < m["lt"]:
            return False
        if m.get("le") is not None and not v <= m["le"]:
            return False
    return True


def validate(config: Any) -> None:
    """Raise :class:`ConfigError` for the first field of ``config`` outside what it allows."""
    for f in dataclasses.fields(config):
        if f.metadata and not _ok(getattr(config, f.name), f.metadata):
            raise ConfigError(f"{f.name} must be {allowed(f)}, not {getattr(config, f.name)!r}")


def toml_fields(cls: type) -> list[dataclasses.Field]:
    """The fields of a config class that a settings file may give."""
    return [f for f in dataclasses.fields(cls) if f.metadata.get("toml", True)]


def doc_of(f: dataclasses.Field) -> str:
    """What a field means, as its :func:`setting` says (``""`` when it says nothing)."""
    return (f.metadata or {}).get("doc", "")


def field_of(cls: type, name: str) -> dataclasses.Field:
    """The field ``name`` of a config class."""
    return next(f for f in dataclasses.fields(cls) if f.name == name)
