"""The PX4 ULog (``.ulg``) format in the source registry (:mod:`mavframes.ingest.logs.sources`).

:func:`sniff` checks the ULog magic (``ULog`` 0x01 0x12 0x35) at byte 0, the way every ULog
file starts. :func:`read` parses the file with pyulog and maps PX4's topics onto MAVLink's
vocabulary (:mod:`mavframes.ingest.logs.ulog`). Only the standard library is imported at module
level; numpy and pyulog load in :func:`read`.
"""

from __future__ import annotations

from pathlib import Path

from mavframes.ingest.logs.sources import Progress, SourceLog

FORMAT = "ulog"
#: The first 7 bytes of every ULog file (then a version byte and the start timestamp [us]).
ULOG_MAGIC = b"ULog\x01\x12\x35"


def sniff(head: bytes) -> bool:
    """Whether ``head`` starts with the ULog magic."""
    return head[: len(ULOG_MAGIC)] == ULOG_MAGIC


def read(path: Path, dialect: str, progress: Progress | None = None) -> SourceLog:
    """A ``.ulg`` as SI columns in MAVLink's vocabulary (:mod:`mavframes.ingest.logs.ulog`)."""
    from mavframes.ingest.logs.ulog import source_log

    return source_log(path, progress)
