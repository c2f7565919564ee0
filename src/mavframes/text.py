"""Text from a vehicle, a log or the file system, made safe to show: :func:`printable`.

A STATUSTEXT, a logged string, a parameter, message or file name can carry any character,
and a terminal obeys some of them: ESC and CSI sequences (colours, clearing the screen, moving
the cursor), OSC sequences (the window title, the clipboard: OSC 52), bidirectional overrides
that reorder a line. :func:`printable` shows each such character as its Python escape
(``\\x1b``, ``\\u202e``) and leaves all other text, letters of every script included, as it is.
Everything mavframes prints or logs to a viewer's event log from such a source goes through it,
where it is printed; what is written for programs (``info --json``, the export) keeps the text
as it came (JSON escapes control characters itself). :func:`for_markup` also escapes the text
for a string rich prints with its markup (``[bold]`` in a STATUSTEXT is shown as it is).

Standard library only: every module may import it (the lowest layer of the import contract);
:func:`for_markup` imports rich's escaping when called.
"""

from __future__ import annotations

import unicodedata

#: Unicode categories shown escaped: controls (C0, DEL, C1), format characters (bidirectional
#: overrides and isolates, zero-width characters), surrogates (the undecodable bytes of a file
#: name, ``os.fsdecode``'s U+DC80..U+DCFF, shown as the bytes: ``\\xff``), line and paragraph
#: separators.
ESCAPED_CATEGORIES: frozenset[str] = frozenset({"Cc", "Cf", "Cs", "Zl", "Zp"})


def _escaped(c: str) -> str:
    n = ord(c)
    if 0xDC80 <= n <= 0xDCFF:  # a byte the file system's encoding could not decode
        n -= 0xDC00
    if n < 0x100:
        return f"\\x{n:02x}"
    return f"\\u{n:04x}" if n < 0x10000 else f"\\U{n:08x}"


def printable(text: str) -> str:
    """``text`` with every character of :data:`ESCAPED_CATEGORIES` (newline and tab too: one
    field is one line) shown as its escape (``"\\x1b[2J"``); other text unchanged."""
    if text.isprintable():
        return text
    return "".join(
        _escaped(c) if unicodedata.category(c) in ESCAPED_CATEGORIES else c for c in text
    )


def for_markup(text: str) -> str:
    """:func:`printable` ``text`` with rich's markup escaped, to put in a string printed with
    markup (``"[bold]x"`` prints as it is)."""
    from rich.markup import escape

    return escape(printable(str(text)))
