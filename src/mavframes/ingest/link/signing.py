"""MAVLink 2 message signing on a live link, with pymavlink's signing support.

:func:`signing_key` reads the secret from the command line: 64 hexadecimal digits (the 32 bytes
themselves), ``@FILE`` (the key or passphrase is the file's first line), or otherwise a
passphrase, hashed with SHA-256 as MAVProxy's ``signing setup`` hashes it.

:func:`signing_state` builds the ``MAVLinkSigning`` that the link's parsers share (the
timestamps of every signed stream seen) and its sender uses (outgoing frames are signed, link
id 0, with a timestamp in 10 us units since 2015-01-01 that never runs back).
:func:`signing_parser_class` is the dialect's ``MAVLink`` with one change to its
``check_signature``: the signature is checked *before* the stream's timestamp is recorded.
pymavlink records the timestamp of any signed frame, good or not, so one forged frame with a
timestamp in the future would make every genuine frame after it "old"; here only a frame that
verifies can move a stream's timestamp. Frames are accepted when their signature verifies and
their timestamp is newer than the stream's last one (a new stream: not more than a minute older
than the newest timestamp seen), as pymavlink decides. Without ``require``, unsigned frames are
accepted and counted; frames that carry a signature that does not verify are always dropped.
"""

from __future__ import annotations

import hashlib
import hmac
import re
import struct
import time
from pathlib import Path
from typing import Any

from mavframes.errors import UserError

#: The MAVLink signing epoch (2015-01-01T00:00:00Z) [Unix s] and the timestamp unit [s].
SIGNING_EPOCH_UNIX_S = 1420070400
TIMESTAMP_UNIT_S = 1e-5
#: A new stream's timestamp may be this far behind ours [timestamp units] (pymavlink: 1 min).
NEW_STREAM_SLACK = 6000 * 1000
#: Signed streams (link id, system, component) remembered at most.
MAX_STREAMS = 4096

_HEX_KEY = re.compile(r"^[0-9a-fA-F]{64}$")


class SigningKeyError(UserError, ValueError):
    """A ``--signing-key`` that cannot be read (one-line message)."""


def signing_key(text: str) -> bytes:
    """The 32-byte secret key of ``text`` (64 hex digits, ``@FILE`` or a passphrase)."""
    if text.startswith("@"):
        path = Path(text[1:])
        try:
            lines = path.read_text(encoding="utf-8").splitlines()
        except OSError as e:
            raise SigningKeyError(f"--signing-key: cannot read {path}: {e.strerror}") from None
        except UnicodeDecodeError:
            raise SigningKeyError(f"--signing-key: {path} is not a text file") from None
        text = lines[0].strip() if lines else ""
    if not text:
        raise SigningKeyError("--signing-key: the key or passphrase is empty")
    if _HEX_KEY.match(text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode("utf-8")).digest()


def timestamp_now() -> int:
    """The signing timestamp of this moment [10 us since 2015-01-01]."""
    return int((time.time() - SIGNING_EPOCH_UNIX_S) / TIMESTAMP_UNIT_S)


def signing_state(dialect: Any, key: bytes, require: bool) -> Any:
    """A ``MAVLinkSigning`` for ``key``; unsigned frames are refused when ``require``."""
    state = dialect.MAVLinkSigning()
    state.secret_key = key
    state.sign_outgoing = True
    state.link_id = 0
    state.timestamp = timestamp_now()
    state.allow_unsigned_callback = _refuse if require else _allow_unsigned
    return state


def _allow_unsigned(mav: Any, msg_id: int) -> bool:
    # pymavlink asks after a bad signature too; a frame whose signature failed is never let in.
    failed = getattr(mav, "_signature_failed", False)
    mav._signature_failed = False
    return not failed


def _refuse(mav: Any, msg_id: int) -> bool:
    mav._signature_failed = False
    return False


_TS = struct.Struct("<IH")


def _check_signature(self: Any, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
    """Signature first, then the timestamp (see the module doc)."""
    signing = self.signing
    tlow, thigh = _TS.unpack(msgbuf[-12:-6])
    timestamp = tlow + (thigh << 32)
    digest = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
    ok = hmac.compare_digest(digest, bytes(msgbuf[-6:]))
    if ok:
        stream = (msgbuf[-13], src_system, src_component)
        last = signing.stream_timestamps.get(stream)
        if last is not None:
            ok = timestamp > last
        else:
            ok = timestamp + NEW_STREAM_SLACK >= signing.timestamp
        if ok:
            if last is None and len(signing.stream_timestamps) >= MAX_STREAMS:
                signing.stream_timestamps.pop(next(iter(signing.stream_timestamps)))
            signing.stream_timestamps[stream] = timestamp
            signing.timestamp = max(signing.timestamp, timestamp)
    self._signature_failed = not ok
    return ok


def signing_parser_class(dialect: Any) -> type:
    """The dialect's ``MAVLink`` class, checking signatures as the module doc says."""
    cls = _classes.get(dialect.__name__)
    if cls is None:
        cls = type("SigningMAVLink", (dialect.MAVLink,), {"check_signature": _check_signature})
        _classes[dialect.__name__] = cls
    return cls


_classes: dict[str, type] = {}
