"""Which files of the command line are logs: files, folders searched recursively, glob patterns.

A file named on the command line is always tried (and lands in the errors if it is not a log).
Inside a folder, and among the matches of a glob pattern, a file is taken when a registered
format of :mod:`mavframes.ingest.logs.sources` recognises its first bytes, or when its name
ends like a log (:data:`LOG_SUFFIXES`, any case) even though no format recognises it (then it
lands in the errors with the reason). Every other file (notes, pictures, a Parquet dataset) is
ignored and only counted. Hidden files and folders (names starting with ``.``) are skipped;
symbolic links to files are followed, links to folders are not (no loops).
"""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass, field
from pathlib import Path

from mavframes.errors import UserError
from mavframes.ingest.logs import sources

#: Names that look like logs (the registered formats' suffixes): a file so named is never
#: ignored silently.
LOG_SUFFIXES: frozenset[str] = frozenset(sources.SUFFIXES)

_GLOB_CHARS = frozenset("*?[")


class DiscoverError(UserError, ValueError):
    """A command-line path that names nothing (one line)."""


@dataclass
class Found:
    """The logs to read (absolute paths, sorted, no duplicates) and what was passed over."""

    logs: list[str] = field(default_factory=list)
    ignored: int = 0  # files in folders or glob matches that are not logs


def _looks_like_log(path: str) -> bool:
    if os.path.splitext(path)[1].lower() in LOG_SUFFIXES:
        return True
    try:
        return sources.sniff(path) is not None
    except sources.SourceError:
        return False  # unreadable and not named like a log: not ours


def _walk(folder: str, skip: frozenset[str]):
    for root, dirs, files in os.walk(folder):
        dirs[:] = sorted(
            d for d in dirs if not d.startswith(".") and os.path.join(root, d) not in skip
        )
        for name in sorted(files):
            path = os.path.join(root, name)
            if not name.startswith(".") and os.path.isfile(path):  # regular files (no FIFOs)
                yield path


def find_logs(paths: list[str | Path], exclude: list[str | Path] = ()) -> Found:
    """The logs among ``paths`` (see the module docstring); ``exclude``: folders not searched.

    Raises :class:`DiscoverError` for a path that does not exist or a pattern that matches
    nothing.
    """
    skip = frozenset(os.path.abspath(p) for p in exclude)
    named: set[str] = set()
    candidates: set[str] = set()
    for p in map(str, paths):
        if os.path.exists(p):
            matches, explicit = [p], True
        elif _GLOB_CHARS & set(p):
            matches, explicit = sorted(glob.glob(p, recursive=True)), False
            if not matches:
                raise DiscoverError(f"no file matches {p}")
        else:
            raise DiscoverError(f"no such file or folder: {p}")
        for m in matches:
            m = os.path.abspath(m)
            if os.path.isdir(m):
                if m not in skip:
                    candidates.update(_walk(m, skip))
            elif explicit:
                named.add(m)
            else:
                candidates.add(m)
    found = Found()
    logs = set(named)
    for c in sorted(candidates - named):
        if _looks_like_log(c):
            logs.add(c)
        else:
            found.ignored += 1
    found.logs = sorted(logs)
    return found
