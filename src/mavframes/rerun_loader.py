"""The Rerun viewer's data loader for every log mavframes reads (``rerun flight.tlog``).

Installing mavframes puts two console scripts on ``PATH`` that run :func:`main`:

* ``rerun-importer-mavframes``: the name Rerun 0.41 looks for (``rerun-importer-`` prefix);
* ``rerun-loader-mavframes``: the older ``rerun-loader-`` prefix, which Rerun 0.41 still runs
  (with a deprecation warning in its log). Installed beside ``rerun-importer-mavframes``, it
  leaves the file to that one (exit 66), so a viewer that runs both loads the log once.

Rerun runs every such executable for each file a user opens (``rerun flight.tlog``, drag and
drop, ``rr.log_file_from_path``) and reads a recording from its standard output; exit code 66
(``rerun.EXTERNAL_IMPORTER_INCOMPATIBLE_EXIT_CODE``) means "not mine". The file is recognised
by content through the source registry (:func:`mavframes.ingest.logs.sources.sniff`: .tlog, .bin,
.ulg, whatever is registered), importing only the standard library until it is known to be a
log, so other files are turned down in milliseconds.

Arguments (Rerun's ``DataLoaderSettings.to_cli_args``):

* ``FILE``: the path to load;
* ``--application-id``: the application of the recording (default ``mavframes``; the layout is
  stored under it);
* ``--recording-id``: the recording to log into (shared with other loaders of the same file);
* ``--opened-application-id`` / ``--opened-recording-id``: what the viewer has open. A flight
  is a recording of its own with its own two clocks, so it is never merged into another one:
  accepted and not used;
* ``--entity-path-prefix``: every entity (and the layout) under this path;
* ``--static`` / ``--timeless``, ``--time_sequence``, ``--time_duration_nanos``,
  ``--time_timestamp_nanos`` (and the older ``--sequence``, ``--time``): where in time to log a
  file that has no time of its own. A flight is logged on its own clocks (``boot_time``,
  ``log_time``), so these are accepted and not used; unknown arguments are ignored too.

A log that is recognised but cannot be read gives one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from mavframes.ingest.logs.sources import FORMATS
from mavframes.text import printable

#: ``rerun.EXTERNAL_IMPORTER_INCOMPATIBLE_EXIT_CODE`` (not imported: rerun is slow to load).
INCOMPATIBLE = 66
IMPORTER_NAME = "rerun-importer-mavframes"
LOADER_NAME = "rerun-loader-mavframes"
DEFAULT_APPLICATION_ID = "mavframes"


def parser() -> argparse.ArgumentParser:
    """The arguments Rerun passes to an external loader (see the module docstring)."""
    p = argparse.ArgumentParser(
        prog=LOADER_NAME,
        description="Rerun data loader for "
        + ", ".join(fmt.description for fmt in FORMATS)
        + ": writes the mavframes recording of FILE to standard output; exit 66 if FILE is not"
        " a log it reads.",
    )
    p.add_argument("filepath", metavar="FILE")
    p.add_argument("--application-id")
    p.add_argument("--recording-id")
    p.add_argument("--opened-application-id")
    p.add_argument("--opened-recording-id")
    p.add_argument("--entity-path-prefix")
    p.add_argument("--static", "--timeless", action="store_true")
    for name in ("--time_sequence", "--sequence", "--time_duration_nanos", "--time"):
        p.add_argument(name, action="append", default=[])
    p.add_argument("--time_timestamp_nanos", action="append", default=[])
    return p


def _defers_to_importer(argv0: str) -> bool:
    """Run as ``rerun-loader-mavframes`` with ``rerun-importer-mavframes`` beside it."""
    exe = Path(argv0)
    if exe.name != LOADER_NAME:
        return False
    return os.access(exe.with_name(IMPORTER_NAME), os.X_OK)


def _recognised(path: Path) -> bool:
    """Whether a registered format claims the file (standard library only)."""
    from mavframes.ingest.logs.sources import SourceError, sniff

    try:
        return path.is_file() and sniff(path) is not None
    except SourceError:
        return False


def main(argv: list[str] | None = None) -> int:
    """Load one file for Rerun; returns the exit code (0, 2, or 66: not a log mavframes reads)."""
    argv0 = sys.argv[0] if argv is None else LOADER_NAME
    args, _unknown = parser().parse_known_args(sys.argv[1:] if argv is None else argv)
    path = Path(args.filepath)
    if (argv is None and _defers_to_importer(argv0)) or not _recognised(path):
        return INCOMPATIBLE
    return _load(path, args)


def _load(path: Path, args: argparse.Namespace) -> int:
    import rerun as rr

    from mavframes.checks import check_vehicles
    from mavframes.config import Config, ConfigError
    from mavframes.ingest.logs.sources import SourceError
    from mavframes.pipeline import read_log
    from mavframes.sinks.rerun_flight import log_flight, log_flight_prefixed

    try:
        cfg = Config()
        flight = read_log(path, cfg)
    except (SourceError, ConfigError, OSError) as e:
        print(f"{LOADER_NAME}: {printable(str(e))}", file=sys.stderr)
        return 2
    flags = check_vehicles(flight.vehicles, cfg.checks)
    rec = rr.RecordingStream(
        args.application_id or DEFAULT_APPLICATION_ID, recording_id=args.recording_id
    )
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    rec.stdout()
    rec.send_recording_name(printable(path.name))
    if args.entity_path_prefix and args.entity_path_prefix.strip("/"):
        log_flight_prefixed(
            rec, flight.vehicles, flags, args.entity_path_prefix, cfg.view, flight.events
        )
    else:
        log_flight(rec, flight.vehicles, flags, cfg.view, flight.events)
    rec.flush()
    rec.disconnect()
    return 0


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())


if __name__ == "__main__":
    run()
