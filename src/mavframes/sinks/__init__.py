"""Sinks: the Rerun recording (scene, plots, flags) and the exported table."""

import os

# A live run's .rrd has no footer, on purpose (rerun_open.open_recording): rerun-sdk's logger,
# set up when rerun is first imported, would warn about it at every run. Its other warnings
# stay (rerun-sdk's own default level); a RUST_LOG of the user's own is left as it is.
if "RUST_LOG" not in os.environ:
    os.environ["RUST_LOG"] = "warn,re_log_encoding::rrd::file_sink=error"

#: Rerun's default ports: the gRPC server and the web viewer (``--grpc-port``, ``--web-port``).
GRPC_PORT = 9876
WEB_PORT = 9090
