"""The errors a user causes and can fix, as one kind: :class:`UserError`.

A bad input file, a bad option, a bad setting, an output that cannot be written, a link or a
viewer that cannot be reached: each module raises its own subclass (``SourceError``,
``ConfigError``, ``SinkError``, ...) with a one-line message for the user, and the command line
catches them all at one place (:func:`mavframes.cli.common.user_errors`), prints the message and
exits with :attr:`UserError.exit_code`. Errors of the program itself are not user errors.

Standard library only: every module may import it (the lowest layer of the import contract).
"""

from __future__ import annotations


class UserError(Exception):
    """An error the user caused and can fix: bad input file, bad option, bad config.

    The message is one line for the user; the command line prints it (``mavframes: <message>``
    on stderr) and exits with :attr:`exit_code`.
    """

    #: The command line's exit status for it: 2, that of every bad input.
    exit_code: int = 2
