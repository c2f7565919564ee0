"""The live link: a MAVLink connection that behaves like a ground station.

:mod:`~mavframes.ingest.link.connection` parses connection strings,
:mod:`~mavframes.ingest.link.transport` opens UDP, TCP and serial ports,
:mod:`~mavframes.ingest.link.receiver` drains them on a thread,
:mod:`~mavframes.ingest.link.signing` checks and makes MAVLink 2 signatures,
:mod:`~mavframes.ingest.link.requests` asks for streams, and
:mod:`~mavframes.ingest.link.link` holds the link itself (:class:`~mavframes.ingest.link.link.Link`:
heartbeats, requests, reconnects, gaps and loss counts).
"""
