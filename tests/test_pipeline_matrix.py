"""Every log × every file command: exit 0, no traceback, outputs that read back.

The logs are every file in ``../shared/data`` whose name a registered format claims
(:data:`mavframes.ingest.logs.sources.SUFFIXES`), so a new shared log joins by itself, and the
simulator's flight written as ``.tlog``, ``.bin`` and ``.ulg``. For each: ``info`` (text and
``--json``), ``export`` to Parquet and to CSV, ``replay`` to ``.rrd``, the Rerun importer (the
executable the viewer runs for a file it opens); then all of them at once
through ``info``, ``export --out DIR`` and ``batch``. What each output must hold is checked
against the others (the same rows in the table, the CSV and the recording), not against a copy
of an earlier run.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from mavframes.ingest.logs.sources import SUFFIXES

from support.cli import mavframes
from support.rrd import Recording
from support.shared import SHARED_DATAFLASH, SHARED_TLOGS, SHARED_ULOG

SHARED_DIRS = (SHARED_TLOGS, SHARED_DATAFLASH, SHARED_ULOG)
#: The importer the viewer runs for each file it opens (installed beside python).
IMPORTER = Path(sys.executable).parent / "rerun-importer-mavframes"


def _shared_logs() -> list[str]:
    found = []
    for folder in SHARED_DIRS:
        if folder.is_dir():
            found += sorted(
                f"{folder.name}/{p.name}"
                for p in folder.iterdir()
                if p.is_file() and p.suffix.lower() in SUFFIXES
            )
    return found


SIM_LOGS = ("sim/flight.tlog", "sim/flight.bin", "sim/flight.ulg")
LOGS = [*_shared_logs(), *SIM_LOGS]


@pytest.fixture(scope="module")
def sim_flight(tmp_path_factory):
    """The simulator's flight (its default plan in a veering wind) in the three formats."""
    out = tmp_path_factory.mktemp("sim")
    r = mavframes("simulate", "--tlog", out / "flight.tlog", "--bin", out / "flight.bin",
                  "--ulog", out / "flight.ulg", "--duration", "120", "--wind-veer", "5",
                  timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr
    return out


def _path(name: str, sim_flight) -> os.PathLike:
    if name.startswith("sim/"):
        return sim_flight / name.removeprefix("sim/")
    folder = {d.name: d for d in SHARED_DIRS}[name.split("/", 1)[0]]
    return folder / name.split("/", 1)[1]


def _clean(r, what: str) -> None:
    assert r.returncode == 0, f"{what}: exit {r.returncode}\n{r.stderr[-3000:]}"
    assert "Traceback" not in r.stderr, f"{what}:\n{r.stderr[-3000:]}"


def test_the_matrix_holds_every_shared_folder_and_file_command():
    """The shared folders are there (in CI) and each gave a log; every command that reads log
    files is in the matrix."""
    if os.environ.get("CI"):
        for folder in SHARED_DIRS:
            assert any(n.startswith(folder.name + "/") for n in LOGS), folder
    from mavframes.cli import COMMANDS
    from mavframes.cli.exits import FILE_COMMANDS

    reads_logs = set(COMMANDS) - {"live", "simulate", "demo"}  # a link, or writes logs
    assert reads_logs == FILE_COMMANDS == {"info", "export", "replay", "batch"}


@pytest.mark.parametrize("name", LOGS)
def test_every_file_command_on_the_log(name, sim_flight, tmp_path):
    log = _path(name, sim_flight)
    r = mavframes("info", log, timeout=300)
    _clean(r, "info")
    assert r.stdout.strip() and log.name in r.stdout
    r = mavframes("info", log, "--json", timeout=300)
    _clean(r, "info --json")

    def no_nan(token: str):
        raise AssertionError(f"info --json wrote {token}")

    doc = json.loads(r.stdout, parse_constant=no_nan)
    assert doc, r.stdout[:200]

    parquet, table_csv, rrd = tmp_path / "t.parquet", tmp_path / "t.csv", tmp_path / "r.rrd"
    _clean(mavframes("export", log, "--out", parquet, timeout=300), "export parquet")
    _clean(mavframes("export", log, "--out", table_csv, timeout=300), "export csv")
    _clean(mavframes("replay", log, "--rrd", rrd, timeout=300), "replay")
    imported = tmp_path / "imported.rrd"
    with imported.open("wb") as out:
        r = subprocess.run([IMPORTER, log], stdout=out, stderr=subprocess.PIPE, text=True,
                           timeout=300, check=False)  # fmt: skip
    _clean(r, "the Rerun importer")

    table = pq.read_table(parquet)
    with table_csv.open(newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == table.column_names
    assert len(rows) - 1 == table.num_rows
    for rec in (Recording(rrd), Recording(imported, footer=False)):
        assert len(rec.recordings) == 1
        if table.num_rows:
            bodies = [p for p in rec.entities if p.endswith("/vehicle/v1/v2/body")]
            assert bodies, sorted(rec.entities)[:20]
            logged = sum(len(rec.column(p, "Transform3D:quaternion")) for p in bodies)
            assert logged == table.num_rows


def test_all_logs_at_once(sim_flight, tmp_path):
    logs = [_path(n, sim_flight) for n in LOGS]
    r = mavframes("info", *logs, timeout=600)
    _clean(r, "info of all")
    r = mavframes("export", *logs, "--out", tmp_path / "tables", timeout=600)
    _clean(r, "export of all")
    written = sorted((tmp_path / "tables").iterdir())
    assert len(written) == len(logs), [p.name for p in written]
    r = mavframes("batch", *logs, "--out", tmp_path / "dataset", "--workers", "2", timeout=900)
    _clean(r, "batch")
    flights = pq.read_table(tmp_path / "dataset" / "flights.parquet")
    assert flights.num_rows >= 1
