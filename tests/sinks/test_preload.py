"""Loading rerun-sdk on a second thread while a log is read (``mavframes.sinks.preload``)."""

from __future__ import annotations

import importlib
import subprocess
import sys
import threading

import pytest

from mavframes.sinks import preload


def test_the_thread_loads_rerun_before_anything_asks_for_it():
    code = (
        "import sys\n"
        "from mavframes.sinks import preload\n"
        "assert 'rerun' not in sys.modules\n"
        "preload.start().join()\n"
        "print(sorted(m for m in ('rerun', 'rerun_bindings') if m in sys.modules))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "['rerun', 'rerun_bindings']"
    assert r.stderr == ""


def test_a_failed_import_is_left_to_the_main_thread(monkeypatch):
    seen: list[BaseException] = []
    monkeypatch.setattr(threading, "excepthook", lambda args: seen.append(args.exc_value))
    missing = "mavframes_no_such_module_for_preload"
    thread = preload.start((missing, "json"))
    thread.join()
    assert not thread.is_alive() and seen == []  # nothing escaped the thread
    with pytest.raises(ModuleNotFoundError, match=missing):
        importlib.import_module(missing)
