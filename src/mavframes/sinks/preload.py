"""Loading rerun-sdk on a second thread while a log is read.

Importing rerun-sdk is about 0.3 s of Python (its archetype classes are built at import), and
pyarrow imports pandas, when it is installed, the first time it converts a Python sequence
(rerun-sdk converts labels, the world's axes and the layout that way) just to ask whether the
sequence is a pandas object: another 0.3 s. Reading, aligning and deriving a log is mostly
NumPy, which releases the GIL, so the two overlap almost entirely on a second core:
:func:`start` begins both imports on a thread before the read, and the recording's first
``import rerun`` then finds the module loaded (or waits for the thread to finish it: Python's
import lock makes the second importer wait, never load twice).

A failed import is not reported by the thread: the import in the main thread fails again, with
its own traceback, where it always did.
"""

from __future__ import annotations

import importlib
import importlib.util
import threading

#: What the recording imports, in order: rerun-sdk, then what pyarrow's pandas probe imports
#: (only where pandas is installed).
MODULES = ("rerun", "pandas", "pyarrow.pandas_compat")


def _import_all(names: tuple[str, ...]) -> None:
    for name in names:
        try:
            if name == "pandas" and importlib.util.find_spec(name) is None:
                return  # not installed: pyarrow's probe is cheap, and so is the rest
            importlib.import_module(name)
        except Exception:  # noqa: BLE001 - the main thread's own import reports it
            return


def start(names: tuple[str, ...] = MODULES) -> threading.Thread:
    """Import ``names`` on a new thread (not a daemon: the interpreter never exits mid-import)
    and return it; joining it is optional."""
    thread = threading.Thread(
        target=_import_all, args=(names,), name="mavframes-preload", daemon=False
    )
    thread.start()
    return thread
