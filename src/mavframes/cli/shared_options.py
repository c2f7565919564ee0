"""The options ``live``, ``replay`` and ``demo`` share, declared once.

Each group of options is a dataclass whose fields are the options (their ``Annotated`` types
carry the flag and the help): :class:`SinkOptions`, where the recording goes, and
:class:`RunOptions`, the settings and ``--overwrite``. A command takes a group as one
keyword-only parameter; :func:`shared_options` puts the group's options in that place of the
signature typer reads (so help lists them there) and, when the command runs, hands it the
group built from them. A new shared option is one field here: every command taking the group
has it.
"""

from __future__ import annotations

import dataclasses
import inspect
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer

from mavframes.cli.common import ConfigOpt, Overwrite, Sinks, WindSource, settings
from mavframes.config import Config
from mavframes.sinks import GRPC_PORT, WEB_PORT

Rrd = Annotated[Path | None, typer.Option("--rrd", help="Record to this .rrd file (headless).")]
Spawn = Annotated[bool, typer.Option("--spawn", help="Start the Rerun viewer and stream to it.")]
Serve = Annotated[
    bool, typer.Option("--serve", help="Serve Rerun's gRPC server and web viewer (see --bind).")
]
Bind = Annotated[
    str, typer.Option("--bind", help="Address --serve listens on (0.0.0.0: the whole network).")
]
GrpcPort = Annotated[
    int, typer.Option("--grpc-port", help="Port of --serve's gRPC server.", min=1, max=65535)
]
WebPort = Annotated[
    int, typer.Option("--web-port", help="Port of --serve's web viewer.", min=1, max=65535)
]
Connect = Annotated[
    str | None,
    typer.Option(
        "--connect", help="Stream to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy."
    ),
]


@dataclasses.dataclass(frozen=True)
class SinkOptions:
    """``--rrd/--spawn/--serve/--bind/--grpc-port/--web-port/--connect``: where the recording
    goes."""

    rrd: Rrd = None
    spawn: Spawn = False
    serve: Serve = False
    bind: Bind = "127.0.0.1"
    grpc_port: GrpcPort = GRPC_PORT
    web_port: WebPort = WEB_PORT
    connect: Connect = None

    def sinks(self, **more: Any) -> Sinks:
        """The :class:`~mavframes.cli.common.Sinks` of these options, with ``more`` of its
        fields (``overwrite``, ``spawn_fallback``)."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return Sinks(**{**fields, **more})


@dataclasses.dataclass(frozen=True)
class RunOptions:
    """``--overwrite/--config/--wind-source``: the run's settings, and whether its outputs may
    replace files already there."""

    overwrite: Overwrite = False
    config: ConfigOpt = None
    wind_source: WindSource = None

    def settings(self) -> Config:
        """The settings file (or the defaults) with ``--wind-source`` applied."""
        return settings(self.config, self.wind_source)


#: The groups :func:`shared_options` expands.
GROUPS = (SinkOptions, RunOptions)

F = TypeVar("F", bound=Callable[..., Any])


def shared_options(command: F) -> F:
    """``command`` with each parameter typed as a group (:data:`GROUPS`) replaced, in typer's
    view, by the group's options; the command is called with the group built from them.

    A field the command declares itself (same name, e.g. to give it its own help) is not added
    again: the command's parameter stands for it and the group gets its value too.
    """
    hints = typing.get_type_hints(command, include_extras=True)
    own = inspect.signature(command).parameters
    params: list[inspect.Parameter] = []
    groups: dict[str, tuple[type, list[str]]] = {}
    for p in own.values():
        group = hints.get(p.name)
        if group not in GROUPS:
            params.append(p.replace(kind=p.KEYWORD_ONLY, annotation=hints.get(p.name, p.empty)))
            continue
        field_hints = typing.get_type_hints(group, include_extras=True)
        names = [f.name for f in dataclasses.fields(group)]
        groups[p.name] = (group, names)
        for f in dataclasses.fields(group):
            if f.name not in own:
                params.append(
                    inspect.Parameter(
                        f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default,
                        annotation=field_hints[f.name],
                    )
                )  # fmt: skip

    def run(**options: Any) -> Any:
        for name, (group, names) in groups.items():
            values = {n: options[n] if n in own else options.pop(n) for n in names}
            options[name] = group(**values)
        return command(**options)

    run.__signature__ = inspect.Signature(params)  # type: ignore[attr-defined]
    run.__annotations__ = {p.name: p.annotation for p in params}
    for attr in ("__module__", "__name__", "__qualname__", "__doc__"):
        setattr(run, attr, getattr(command, attr))
    return run  # type: ignore[return-value]
