"""Sinks: the Rerun recording (scene, plots, flags) and the exported table."""

from __future__ import annotations

import os
from collections.abc import MutableMapping

#: Rerun's default ports: the gRPC server and the web viewer (``--grpc-port``, ``--web-port``).
GRPC_PORT = 9876
WEB_PORT = 9090

#: rerun-sdk's log filter for the command line: its own warnings, less the one about a live run's
#: ``.rrd`` without a footer, which is on purpose (``footer`` of
#: :func:`~mavframes.sinks.rerun_open.open_recording`).
RUST_LOG_FILTER = "warn,re_log_encoding::rrd::file_sink=error"


def quiet_rerun_log(environ: MutableMapping[str, str] = os.environ) -> None:
    """Set ``RUST_LOG`` to :data:`RUST_LOG_FILTER` unless the user has a ``RUST_LOG`` of their own.

    rerun-sdk reads it once, when its native module is first imported: the program calls this
    at its start (:func:`mavframes.cli.main`), before any command imports rerun.
    """
    environ.setdefault("RUST_LOG", RUST_LOG_FILTER)
