"""Sinks: the Rerun recording (scene, plots, flags) and the exported table."""

#: Rerun's default ports: the gRPC server and the web viewer (``--grpc-port``, ``--web-port``).
GRPC_PORT = 9876
WEB_PORT = 9090
