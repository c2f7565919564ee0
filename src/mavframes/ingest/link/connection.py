"""Connection strings of a live MAVLink link, checked before anything is opened.

Accepted forms (MAVProxy style)::

    udpin:HOST:PORT     listen for UDP (the usual ground-station side: udpin:0.0.0.0:14550)
    udp:HOST:PORT       the same as udpin (MAVProxy's spelling)
    udpout:HOST:PORT    send UDP to HOST:PORT, receive the replies on the same socket
    tcp:HOST:PORT       connect to a TCP server (SITL: tcp:127.0.0.1:5760)
    tcpin:HOST:PORT     listen for one TCP client at a time
    DEVICE[,BAUD]       a serial device path: /dev/ttyUSB0, /dev/serial/by-id/..., COM3

Anything else is refused with :class:`ConnectionStringError` (a ``ValueError``) naming the forms,
instead of pymavlink's guessing (there a bare ``host:port`` becomes UDP, a serial path that holds a
``:`` becomes UDP too, and an existing regular file becomes a log reader).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from mavframes.errors import UserError
from mavframes.ingest.logs import sources

Kind = Literal["udpin", "udpout", "tcp", "tcpin", "serial"]

ACCEPTED_FORMS = (
    "udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT, "
    "or a serial device path (/dev/ttyUSB0, COM3) with an optional ,BAUD"
)

_NETWORK_PREFIXES: dict[str, Kind] = {
    "udpin": "udpin",
    "udp": "udpin",
    "udpout": "udpout",
    "tcp": "tcp",
    "tcpin": "tcpin",
}
# Prefixes pymavlink knows that a ground-station frame monitor does not offer.
_UNSUPPORTED_PREFIXES = ("udpbcast", "mcast", "uds", "unix", "ws", "wss", "wsserver", "csv")
#: Files a user may pass by mistake as a serial device: refused with "replay it instead". The
#: logs mavframes reads (the registry's suffixes), and files that are recordings, not devices:
#: MAVProxy's raw byte log of a link (.rlog), a DataFlash log downloaded as text or another
#: tool's log (.log), raw MAVLink captures (.mavlink, .raw) and a Rerun recording (.rrd).
_LOG_SUFFIXES = (*sources.SUFFIXES, ".rlog", ".log", ".mavlink", ".raw", ".rrd")
_WINDOWS_PORT = re.compile(r"^(\\\\\.\\)?COM[0-9]+$", re.IGNORECASE)
_HOST = re.compile(r"^[A-Za-z0-9._-]+$")


class ConnectionStringError(UserError, ValueError):
    """A connection string that is not one of :data:`ACCEPTED_FORMS` (one-line message)."""


@dataclass(frozen=True)
class ConnectionSpec:
    """A checked connection: what to open and how.

    ``host``/``port`` are set for the network kinds, ``device`` for ``serial``; ``baud`` is the
    serial line rate in bit/s (kept, but unused, for the network kinds).
    """

    kind: Kind
    text: str
    host: str | None = None
    port: int | None = None
    device: str | None = None
    baud: int = 57600

    @property
    def is_stream(self) -> bool:
        """True for TCP and serial: byte streams that can drop and be reopened."""
        return self.kind in ("tcp", "tcpin", "serial")

    @property
    def mavutil_device(self) -> str:
        """The device string pymavlink's ``mavutil.mavlink_connection`` reads without guessing."""
        if self.kind == "serial":
            assert self.device is not None
            return self.device
        return f"{self.kind}:{self.host}:{self.port}"

    def __str__(self) -> str:
        if self.kind == "serial":
            return f"{self.device}@{self.baud}"
        return self.mavutil_device


def _fail(text: str, why: str) -> ConnectionStringError:
    return ConnectionStringError(f"bad connection {text!r}: {why}; accepted: {ACCEPTED_FORMS}")


def _check_baud(text: str, baud: object) -> int:
    try:
        value = int(str(baud).strip())
    except ValueError:
        raise _fail(text, f"baud {baud!r} is not an integer") from None
    if value <= 0:
        raise _fail(text, f"baud {value} must be positive")
    return value


def _parse_host_port(text: str, kind: Kind, rest: str) -> ConnectionSpec:
    parts = rest.split(":")
    if len(parts) != 2:
        raise _fail(text, f"{kind} needs exactly HOST:PORT after the prefix (no IPv6)")
    host, port_text = parts[0].strip(), parts[1].strip()
    if not host or not _HOST.match(host):
        raise _fail(text, f"host {host!r} is not a host name or IPv4 address")
    if not port_text.isdigit():
        raise _fail(text, f"port {port_text!r} is not a number")
    port = int(port_text)
    if not 1 <= port <= 65535:
        raise _fail(text, f"port {port} is outside 1..65535")
    return ConnectionSpec(kind=kind, text=text, host=host, port=port)


def parse_connection(text: str, baud: int = 57600) -> ConnectionSpec:
    """Check a MAVProxy-style connection string and say what it opens.

    Parameters
    ----------
    text : str
        One of :data:`ACCEPTED_FORMS`.
    baud : int
        Serial line rate [bit/s] unless the string carries its own ``,BAUD``.

    Returns
    -------
    ConnectionSpec

    Raises
    ------
    ConnectionStringError
        A ``ValueError`` with a one-line message naming the accepted forms.
    """
    if not isinstance(text, str) or not text.strip():
        raise _fail(str(text), "it is empty")
    s = text.strip()
    prefix, sep, rest = s.partition(":")
    key = prefix.lower()
    if sep and key in _NETWORK_PREFIXES:
        spec = _parse_host_port(text, _NETWORK_PREFIXES[key], rest)
        return ConnectionSpec(spec.kind, text, spec.host, spec.port, baud=_check_baud(text, baud))
    if sep and key in _UNSUPPORTED_PREFIXES:
        raise _fail(text, f"'{key}:' links are not supported")
    device, comma, baud_text = s.rpartition(",") if "," in s else (s, "", "")
    if not comma:
        device, baud_text = s, str(baud)
    device = device.strip()
    if device.startswith("/") or _WINDOWS_PORT.match(device):
        if device.lower().endswith(_LOG_SUFFIXES):
            raise _fail(text, "this is a log file, not a live link (replay it instead)")
        if device.endswith("/"):
            raise _fail(text, "a serial device path cannot be a folder")
        return ConnectionSpec("serial", text, device=device, baud=_check_baud(text, baud_text))
    if sep and rest and rest.split(":")[-1].isdigit():
        raise _fail(text, f"no link type given (did you mean udpin:{s} or tcp:{s}?)")
    raise _fail(text, "not a link type this monitor opens")
