"""Log files: each format's reader and the registry that picks one by the file's content.

:mod:`~mavframes.ingest.logs.sources` is the registry
(:data:`~mavframes.ingest.logs.sources.FORMATS`) and the one interface every reader returns
(:class:`~mavframes.ingest.logs.sources.SourceLog`);
``tlog*`` read MAVLink telemetry logs, ``dataflash*`` ArduPilot's onboard ``.bin``, ``ulog*``
PX4's ``.ulg``, and :mod:`~mavframes.ingest.logs.playback` plays a ``.tlog`` at its own pace.
"""
