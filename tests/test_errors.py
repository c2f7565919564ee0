"""Every error a user can cause is a :class:`~mavframes.errors.UserError`; the program's own
errors are not (the command line prints the first kind in one line, exit status 2)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import mavframes
from mavframes.errors import UserError

#: The exception classes of the package that are not the user's doing: signals between parts
#: of the program, or failures it records rather than reports.
PROGRAM_ERRORS = {
    "mavframes.ingest.link.transport.LinkDown",  # the link reconnects
    "mavframes.ingest.logs.dataflash_si._Units",  # a field's units, turned into a SourceError
    "mavframes.fleet.run.WorkerFailed",  # recorded in errors.parquet, the batch goes on
    "mavframes.sim.live._Stop",  # the simulator's own stop
    "mavframes.cli.exits.Interrupted",  # a signal: exit status 130 or 143
}


def _exception_classes() -> dict[str, type]:
    """Every exception class defined in the package, by its qualified name."""
    found = {}
    for info in pkgutil.walk_packages(mavframes.__path__, "mavframes."):
        if info.name == "mavframes.__main__":  # runs the command line
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if (
                inspect.isclass(obj)
                and issubclass(obj, BaseException)
                and obj.__module__ == info.name
            ):
                found[f"{info.name}.{name}"] = obj
    return found


def test_every_error_a_user_can_cause_is_a_user_error():
    classes = _exception_classes()
    assert "mavframes.errors.UserError" in classes
    user = {name for name, cls in classes.items() if issubclass(cls, UserError)}
    assert set(classes) - user == PROGRAM_ERRORS
    for name in (
        "mavframes.ingest.logs.sources.SourceError",
        "mavframes.ingest.logs.sources.UnknownFormat",
        "mavframes.ingest.logs.tlog.TlogError",
        "mavframes.ingest.logs.ulog.UlogError",
        "mavframes.ingest.logs.dataflash.DataFlashError",
        "mavframes.ingest.link.connection.ConnectionStringError",
        "mavframes.ingest.link.signing.SigningKeyError",
        "mavframes.ingest.link.transport.LinkOpenError",
        "mavframes.sinks.export.ExportError",
        "mavframes.sinks.rerun_open.SinkError",
        "mavframes.settings.ConfigError",
        "mavframes.cli.common.BadInput",
        "mavframes.fleet.discover.DiscoverError",
        "mavframes.fleet.run.SchedulerError",
        "mavframes.fleet.store.DatasetError",
    ):
        assert name in user, name
        assert classes[name].exit_code == 2


def test_a_user_error_keeps_the_kind_callers_catch():
    """The classes keep their former bases: code catching ValueError or OSError still does."""
    from mavframes.ingest.link.transport import LinkOpenError
    from mavframes.ingest.logs.sources import SourceError
    from mavframes.settings import ConfigError
    from mavframes.sinks.export import ExportError

    assert issubclass(SourceError, ValueError) and issubclass(ConfigError, ValueError)
    assert issubclass(ExportError, OSError) and issubclass(LinkOpenError, OSError)
    e = LinkOpenError("cannot open", permanent=True)
    assert isinstance(e, UserError) and e.permanent and str(e) == "cannot open"
