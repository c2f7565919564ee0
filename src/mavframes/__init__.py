"""mavframes: the coordinate frames of a fixed-wing UAV from its MAVLink telemetry.

Data flows one way: :mod:`mavframes.ingest` (messages -> time-aligned columns) ->
:mod:`mavframes.derive` (calls the pure maths of :mod:`mavframes.frames`) -> :mod:`mavframes.sinks`
(Rerun, tables).
"""

__version__ = "0.1.0"
