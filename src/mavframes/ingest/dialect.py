"""MAVLink message layouts, taken from pymavlink's generated dialect classes.

This module is the only place that knows how a message's payload is laid out. Everything comes
from the ``MAVLink_<name>_message`` classes of ``pymavlink.dialects.v20.<dialect>``: the wire
order of the fields (``ordered_fieldnames``), their types and array lengths (the ``unpacker``
struct format, which is what pymavlink itself decodes with), ``crc_extra``, and which fields are
MAVLink 2 extensions (the generated constructors give exactly those a default value). A new
dialect or message therefore costs no code here.

Payloads are little-endian and packed (no padding), in wire order: the base fields sorted by type
size, then the extension fields. A MAVLink 1 frame carries at most :attr:`MessageLayout.wire_length`
bytes, a MAVLink 2 frame up to :attr:`MessageLayout.wire_length_v2` with trailing zero bytes
truncated; a decoder pads the missing tail with zeros, as pymavlink does.
"""

from __future__ import annotations

import functools
import importlib
import re
import struct
import types
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np

from mavframes.ingest import inputs

#: The message types the frame monitor reads (the input registry's,
#: :data:`mavframes.ingest.inputs.MESSAGES`). :func:`wanted_types` drops the ones a dialect lacks
#: (WIND, AOA_SSA and SIMSTATE are ArduPilot messages, absent from e.g. ``common``).
WANTED: tuple[str, ...] = inputs.WANTED

DEFAULT_DIALECT = "ardupilotmega"

# struct format codes used by pymavlink's generated unpackers -> little-endian numpy codes.
_NUMPY_CODE = {
    "b": "i1",
    "B": "u1",
    "h": "<i2",
    "H": "<u2",
    "i": "<i4",
    "I": "<u4",
    "q": "<i8",
    "Q": "<u8",
    "f": "<f4",
    "d": "<f8",
}
_TOKEN = re.compile(r"(\d*)([a-zA-Z?])")


@dataclass(frozen=True)
class Field:
    """One payload field.

    ``dtype`` is the numpy type of one element (``<f4``, ``u1``, ...) or ``S<n>`` for a ``char[n]``
    string. ``count`` is the array length (``0`` for a scalar and for a string, which pymavlink
    returns as one ``bytes`` value). ``offset`` is the byte offset in the full payload.
    """

    name: str
    dtype: np.dtype
    count: int
    offset: int
    extension: bool

    @property
    def size(self) -> int:
        """Bytes the field occupies on the wire."""
        return self.dtype.itemsize * max(self.count, 1)


@dataclass(frozen=True)
class MessageLayout:
    """Wire layout of one message type of a dialect.

    Attributes
    ----------
    name, msgid, crc_extra
        As pymavlink gives them (``msgname``, ``id``, ``crc_extra``).
    wire_length
        Payload bytes of the base fields: the MAVLink 1 length (MAVLink 2 ``min`` length).
    wire_length_v2
        Payload bytes including the MAVLink 2 extension fields (= ``unpacker.size``).
    fields
        :class:`Field` s in wire order.
    dtype
        Structured little-endian packed dtype of the full payload (itemsize ``wire_length_v2``),
        field names as pymavlink's; ``np.frombuffer(payload, dtype)`` decodes a zero-padded payload.
    instance_field
        pymavlink's ``instance_field`` (the field telling instances apart), or None.
    chars_as_str
        How the pymavlink class presents ``char[n]`` fields: ``True`` (pymavlink 2.4.50) as
        ``str``, cut at the first NUL and decoded as ASCII with U+FFFD for other bytes;
        ``False`` (older releases) as ``bytes`` with the trailing NULs stripped.
    message_class
        The pymavlink class itself.
    """

    name: str
    msgid: int
    crc_extra: int
    wire_length: int
    wire_length_v2: int
    fields: tuple[Field, ...]
    dtype: np.dtype
    instance_field: str | None = None
    chars_as_str: bool = False
    message_class: type = field(default=object, repr=False, compare=False)

    @property
    def field_names(self) -> tuple[str, ...]:
        """Field names in wire order."""
        return tuple(f.name for f in self.fields)


def load_dialect(name: str = DEFAULT_DIALECT) -> types.ModuleType:
    """The generated MAVLink 2 dialect module ``pymavlink.dialects.v20.<name>``.

    Raises
    ------
    ValueError
        If pymavlink has no such dialect.
    """
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise ValueError(f"invalid MAVLink dialect name {name!r}")
    try:
        return importlib.import_module(f"pymavlink.dialects.v20.{name}")
    except ImportError as exc:
        raise ValueError(f"pymavlink has no MAVLink 2 dialect {name!r}") from exc


def _extension_count(cls: type) -> int:
    """Number of extension fields: the generated constructor gives exactly those a default
    (its ``__defaults__``; ``inspect.signature`` of every message took 20 ms of start-up)."""
    return len(cls.__init__.__defaults__ or ())


def _chars_as_str(cls: type, fields: list[Field]) -> bool:
    """Whether the class turns ``char[n]`` fields into ``str`` (probed on one instance)."""
    by_name = {f.name: f for f in fields}
    chars = [f.name for f in fields if f.dtype.kind == "S"]
    if not chars:
        return False
    args = []
    for name in cls.fieldnames:
        f = by_name[name]
        args.append(b"A\x00B" if f.dtype.kind == "S" else [0] * f.count if f.count else 0)
    value = getattr(cls(*args), chars[0])
    if value == "A":
        return True
    if value in (b"A\x00B", b"A"):
        return False
    raise ValueError(f"{cls.msgname}: unknown char field decoding ({value!r} for b'A\\x00B')")


def layout_of(cls: type) -> MessageLayout:
    """The :class:`MessageLayout` of one pymavlink message class."""
    fmt = cls.unpacker.format
    if isinstance(fmt, bytes):
        fmt = fmt.decode()
    if fmt[:1] != "<":
        raise ValueError(f"{cls.msgname}: unexpected struct format {fmt!r}")
    tokens = _TOKEN.findall(fmt[1:])
    names = list(cls.ordered_fieldnames)
    if len(tokens) != len(names):
        raise ValueError(f"{cls.msgname}: {len(tokens)} struct fields for {len(names)} names")
    n_ext = _extension_count(cls)
    fields_: list[Field] = []
    offset = 0
    for i, (name, (count_s, code)) in enumerate(zip(names, tokens, strict=True)):
        count = int(count_s) if count_s else 1
        if code in ("s", "c"):
            dt, n = np.dtype(f"S{count}"), 0
        elif code in _NUMPY_CODE:
            dt, n = np.dtype(_NUMPY_CODE[code]), (count if count > 1 else 0)
        else:
            raise ValueError(f"{cls.msgname}.{name}: unsupported struct code {code!r}")
        f = Field(name, dt, n, offset, extension=i >= len(names) - n_ext)
        fields_.append(f)
        offset += f.size
    if offset != cls.unpacker.size:
        size = cls.unpacker.size
        raise ValueError(f"{cls.msgname}: layout is {offset} bytes, pymavlink's {size}")
    base, full = wire_lengths(cls)
    if (base, full) != (sum(f.size for f in fields_ if not f.extension), offset):
        raise ValueError(f"{cls.msgname}: native format disagrees with the struct format")
    dtype = np.dtype(
        {
            "names": [f.name for f in fields_],
            "formats": [(f.dtype, (f.count,)) if f.count else f.dtype for f in fields_],
            "offsets": [f.offset for f in fields_],
            "itemsize": offset,
        }
    )
    return MessageLayout(
        name=cls.msgname,
        msgid=int(cls.id),
        crc_extra=int(cls.crc_extra),
        wire_length=base,
        wire_length_v2=offset,
        fields=tuple(fields_),
        dtype=dtype,
        instance_field=cls.instance_field,
        chars_as_str=_chars_as_str(cls, fields_),
        message_class=cls,
    )


def wire_lengths(cls: type) -> tuple[int, int]:
    """The payload lengths of a message class without building its layout [bytes]: the fields
    before the extensions (:attr:`MessageLayout.wire_length`, a MAVLink 1 frame's) and all of
    them (:attr:`MessageLayout.wire_length_v2`), from its ``native_format`` (one struct code per
    field, wire order) and ``array_lengths``."""
    codes = bytes(cls.native_format).decode("ascii").removeprefix("<")
    lengths = cls.array_lengths
    sizes = [struct.calcsize("<" + c) * max(1, n) for c, n in zip(codes, lengths, strict=True)]
    return sum(sizes[: len(sizes) - _extension_count(cls)]), sum(sizes)


class Layouts(Mapping[int, MessageLayout]):
    """The layouts of every message of a dialect by message id, each built on first use.

    Building all of them (~300 in ardupilotmega) took ~10 ms of every command's start-up; a
    decoder needs the full layout only of the messages it decodes. What it checks of every
    frame (:meth:`crc_extra`, :meth:`wire_length`, :meth:`name_of`) comes from the class.
    """

    def __init__(self, module: types.ModuleType) -> None:
        self._classes = {int(mid): cls for mid, cls in sorted(module.mavlink_map.items())}
        self._built: dict[int, MessageLayout] = {}
        #: Message name -> id.
        self.ids_by_name = {cls.msgname: mid for mid, cls in self._classes.items()}

    def __getitem__(self, msgid: int) -> MessageLayout:
        lay = self._built.get(msgid)
        if lay is None:
            lay = self._built[msgid] = layout_of(self._classes[msgid])
        return lay

    def __iter__(self) -> Iterator[int]:
        return iter(self._classes)

    def __len__(self) -> int:
        return len(self._classes)

    def __contains__(self, msgid: object) -> bool:
        return msgid in self._classes

    def crc_extra(self, msgid: int) -> int:
        return int(self._classes[msgid].crc_extra)

    def wire_length(self, msgid: int) -> int:
        """:attr:`MessageLayout.wire_length` of a message (MAVLink 1 payload length)."""
        return wire_lengths(self._classes[msgid])[0]

    def name_of(self, msgid: int) -> str:
        return self._classes[msgid].msgname


class LayoutsByName(Mapping[str, MessageLayout]):
    """The same layouts by message name."""

    def __init__(self, by_id: Layouts) -> None:
        self._by_id = by_id

    def __getitem__(self, name: str) -> MessageLayout:
        return self._by_id[self._by_id.ids_by_name[name]]

    def __iter__(self) -> Iterator[str]:
        return iter(self._by_id.ids_by_name)

    def __len__(self) -> int:
        return len(self._by_id)

    def __contains__(self, name: object) -> bool:
        return name in self._by_id.ids_by_name


@functools.lru_cache(maxsize=8)
def layouts(dialect_name: str = DEFAULT_DIALECT) -> Layouts:
    """Layouts of every message of a dialect, by message id (built on first use)."""
    return Layouts(load_dialect(dialect_name))


@functools.lru_cache(maxsize=8)
def layouts_by_name(dialect_name: str = DEFAULT_DIALECT) -> LayoutsByName:
    """Layouts of every message of a dialect, by message name."""
    return LayoutsByName(layouts(dialect_name))


def wanted_types(dialect_name: str = DEFAULT_DIALECT) -> tuple[str, ...]:
    """:data:`WANTED` without the types the dialect lacks."""
    names = layouts_by_name(dialect_name)
    return tuple(n for n in WANTED if n in names)
