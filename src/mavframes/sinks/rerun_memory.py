"""What a recording's sinks hold in memory: how often it cuts what was logged into chunks
(rerun-sdk's micro-batching), and what ``--serve``'s server keeps for viewers yet to connect.

rerun-sdk gathers logged rows and cuts them into one chunk per entity path at each tick of its
batcher (``flush_tick``; 0.2 s by default) or when 2 MiB have gathered. The live logger logs
about twenty entity paths per attitude sample, so at rerun's default a live vehicle makes about
100 chunks a second whatever its rate. Each chunk costs about 1.3 kB of the ``.rrd`` file beside
its data; rerun-sdk's file sink also keeps an index entry of every chunk written (about 2.5 kB
in a live recording) in memory until the file is closed, to write it as the file's footer, so a
live run's ``.rrd`` is written without a footer (``open_recording(footer=False)``), which keeps
its memory flat.

A recording written only to a file (no viewer watching it live) is also cut every
:data:`FILE_FLUSH_TICK_S`: a chunk per entity path a second, five times fewer than rerun's
default, a smaller file. Not longer: each tick cuts everything gathered since the last at once,
a burst of work on the monitor's core that makes the rows due meanwhile late (at 5,000 msg/s a
10 s tick held rows up to 0.25 s past ``live_delay_s``; bench/README.md). A viewer
(``--spawn``, ``--serve``, ``--connect``) keeps rerun's default tick, so that it follows the
flight smoothly. The ``RERUN_FLUSH_TICK_SECS`` environment variable, when set, is left to rerun.

The gRPC server of ``--serve`` runs in this process and keeps what was logged for the viewers
that connect later, up to a limit (rerun's default: 1 GiB), then drops the oldest: here
:data:`SERVER_MEMORY_LIMIT`. A viewer that connects late sees the newest part of a long flight
(the ``.rrd`` has all of it). A viewer that stops reading (``--connect``/``--spawn``) does not
make this process hold more: rerun-sdk's gRPC client bounds what it keeps (bench/README.md).
"""

from __future__ import annotations

import os
from datetime import timedelta

import rerun as rr

#: The batcher's tick of a recording written only to files [s]: also what a sudden end of the
#: process (SIGKILL, power loss) can lose at most; the rest of the recording stays readable.
FILE_FLUSH_TICK_S = 1.0
#: What ``--serve``'s gRPC server keeps for viewers yet to connect (rerun's size syntax).
SERVER_MEMORY_LIMIT = "200MB"


def batcher_config(viewer: bool) -> rr.ChunkBatcherConfig | None:
    """The batcher configuration of a new recording (None: rerun's own, or the environment's).

    Parameters
    ----------
    viewer
        Whether a viewer receives the recording live.
    """
    if viewer or "RERUN_FLUSH_TICK_SECS" in os.environ:
        return None
    return rr.ChunkBatcherConfig(flush_tick=timedelta(seconds=FILE_FLUSH_TICK_S))
