"""Output files are never destroyed without notice: what an output path holds, and how it opens.

The rule every command follows (``--rrd``, ``--export``, ``export --out``, ``simulate``'s files):

* a path that holds nothing is created (exclusively: a file that appears meanwhile is not
  truncated);
* a path that holds a regular file, or a symbolic link (to a file, or dangling), is an existing
  output: it is refused unless ``--overwrite`` is given. With ``--overwrite`` the path itself is
  replaced - a symbolic link is replaced by the new file and the file it pointed to is left as
  it was (a link is never followed to replace its target);
* a path that is, or links to, a device, a pipe or a socket (``/dev/null``, ``/dev/full``,
  ``/dev/stdout``) is written into: there is nothing there to destroy;
* a directory is refused.

Standard library only (``info`` and the export use it without Rerun).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path


def writes_into(path: Path) -> bool:
    """Whether ``path`` is, or links to, something written into rather than replaced: a device,
    a pipe or a socket."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


def existing_output(path: Path) -> str | None:
    """What an output written to ``path`` would replace, in words (``"a file"``, ``"a symbolic
    link to ..."``), or None when nothing would be: the path is free, or is written into
    (:func:`writes_into`)."""
    if path.is_symlink():
        if writes_into(path):
            return None
        target = os.readlink(path)
        dangling = "" if path.exists() else ", dangling"
        return f"a symbolic link (to {target}{dangling})"
    if not os.path.lexists(path) or writes_into(path):
        return None
    if path.is_dir():
        return "a directory"
    return "a file"


def refusal(path: Path, option: str, overwrite: bool) -> str | None:
    """The one-line reason ``option path`` may not be written, or None when it may.

    A directory is always refused; an existing output (:func:`existing_output`) unless
    ``overwrite``.
    """
    what = existing_output(path)
    if what == "a directory":
        return f"{option} {path}: is a directory"
    if what is not None and not overwrite:
        return f"{option} {path}: {what} is already there; give --overwrite to replace it"
    return None


def unlink_symlink(path: Path) -> None:
    """Remove a symbolic link at ``path`` that an output replaces (not one to a device): a
    writer that opens ``path`` then creates a new file instead of truncating the link's target."""
    if path.is_symlink() and not writes_into(path):
        path.unlink()


def open_new(path: Path, overwrite: bool) -> int:
    """Open ``path`` for writing as this module's rule says; returns the descriptor.

    A device, pipe or socket is opened as it is. Otherwise, with ``overwrite``, what the path
    holds (a file or a symbolic link, never the link's target) is removed first; then the file
    is created exclusively, without following a link (so nothing that appears meanwhile is
    truncated). Raises ``OSError`` (``FileExistsError`` when ``path`` holds something and
    ``overwrite`` is False).
    """
    if writes_into(path):
        return os.open(path, os.O_WRONLY | getattr(os, "O_CLOEXEC", 0))
    if overwrite and (path.is_symlink() or path.is_file()):
        os.unlink(path)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
    return os.open(path, flags | getattr(os, "O_CLOEXEC", 0), 0o666)
