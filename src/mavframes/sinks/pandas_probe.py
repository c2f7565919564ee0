"""Keeping pyarrow's pandas probe from importing pandas in a process that never uses it.

The first time pyarrow converts a Python sequence (``pa.array([...])``; rerun-sdk converts the
world's axes, labels and the layout that way) it imports pandas, when pandas is installed, only
to ask whether the sequence is a pandas object: about 0.3 s and 35 MB of a 1.7 s replay.
:func:`skip_pandas_probe` lets that first probe find no pandas, so pyarrow answers "not a
pandas object" from then on without importing it.

Only for a process that hands pyarrow no pandas objects (``replay`` and ``demo`` run as the
program): after the skip, ``pa.array(pandas.Series(...))`` is converted as a plain sequence
until pyarrow's pandas-specific calls (``to_pandas``, ``from_pandas``), which import pandas
again when asked, have run. The command-line entry point calls it only when it owns the
process, never inside a library call or a test run.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys


class _HidePandas(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None) -> importlib.machinery.ModuleSpec | None:
        if name == "pandas":
            raise ModuleNotFoundError("hidden from pyarrow's probe", name=name)
        return None


def skip_pandas_probe() -> bool:
    """Run pyarrow's pandas probe with pandas hidden; True if it was run (pandas was not
    imported yet), False if there was nothing to save."""
    if "pandas" in sys.modules:
        return False
    import pyarrow as pa

    hide = _HidePandas()
    sys.meta_path.insert(0, hide)
    try:
        pa.array([0])  # the probe: a Python list, not a NumPy array
    finally:
        sys.meta_path.remove(hide)
    return "pandas" not in sys.modules
