"""The dataset on disk: where each part lives, atomic writes, what is done, compaction.

Layout of ``DATASET``::

    rows/sysid=S/date=YYYY-MM-DD/<log_id>-c<compid>.parquet   one vehicle's rows of one UTC day
    flights.parquet                                            one row per (log, vehicle)
    errors.parquet                                             one row per log that failed
    _state/settings.json                                       what the rows were derived with
    _state/logs/<log_id>.flights.parquet                       a log's flight rows: it is done
    _state/logs/<log_id>.error.parquet                         a log's error: it is done too
    _state/paths.parquet                                       path, size, mtime -> log_id
    _tmp/                                                      files being written

Every file is written under ``_tmp/`` and renamed into place (``os.replace``, atomic on one
filesystem), so a reader never sees half a file. A log's row files are renamed first and its
``_state/logs`` part last: the part is the log's commit. An interrupted batch leaves at most the
row files of the log it was writing (complete files, the same names and contents the next run
writes again) and its files under ``_tmp/``, which the next run removes. ``flights.parquet`` and
``errors.parquet`` are rebuilt from the parts by the driver (:class:`Catalogue`) every
:data:`~mavframes.fleet.run.COMPACT_EVERY` logs and at the end of every run, so they list
exactly the committed logs. Names starting with ``_`` are skipped by pyarrow.dataset, Dask and
pandas, which read ``rows/`` or the dataset folder.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import uuid
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

import pyarrow as pa
import pyarrow.parquet as pq

from mavframes.errors import UserError

#: Version of the layout above, in ``_state/settings.json``.
LAYOUT_VERSION = 1

#: Hexadecimal digits of the SHA-256 of a log's bytes that make its ``log_id``.
LOG_ID_HEX = 16

if TYPE_CHECKING:  # pragma: no cover
    from mavframes.config import Config


class DatasetError(UserError, ValueError):
    """The output folder cannot take this batch (one line)."""


def content_id(path: str | Path) -> str:
    """A log's identity: the first :data:`LOG_ID_HEX` hex digits of the SHA-256 of its bytes."""
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()[:LOG_ID_HEX]


def path_id(path: str) -> str:
    """A stand-in identity for a file that could not be read at all (from its path)."""
    return "path-" + hashlib.sha256(path.encode()).hexdigest()[:LOG_ID_HEX]


def settings_of(config: Config) -> dict:
    """What the derived numbers depend on: every section of the settings but the view and the
    link (of which only the dialect counts)."""
    d = asdict(config)
    dialect = d.get("link", {}).get("dialect")
    d = {k: v for k, v in d.items() if k not in ("view", "link")}
    d["dialect"] = dialect
    text = json.dumps(d, sort_keys=True, default=repr)
    return {"layout": LAYOUT_VERSION, "settings_sha256": hashlib.sha256(text.encode()).hexdigest()}


class Dataset:
    """One dataset folder (see the module docstring); safe to use from many processes."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.rows = self.root / "rows"
        self.state = self.root / "_state"
        self.parts = self.state / "logs"
        self.tmp = self.root / "_tmp"
        self.flights = self.root / "flights.parquet"
        self.errors = self.root / "errors.parquet"
        self.paths_cache = self.state / "paths.parquet"

    # -- the driver ---------------------------------------------------------------------------
    def open(self, config: Config) -> None:
        """Create the folders, check the settings match earlier runs, clear leftover temp files.

        Raises :class:`DatasetError` for a folder that is not a dataset (not empty, no
        settings) or one made with other settings.
        """
        settings = settings_of(config)
        marker = self.state / "settings.json"
        if marker.exists():
            old = json.loads(marker.read_text())
            if old != settings:
                raise DatasetError(
                    f"{self.root} was made with other settings (layout {old.get('layout')},"
                    f" settings {old.get('settings_sha256', '?')[:12]}); write to a new --out"
                )
        elif self.root.exists() and any(self.root.iterdir()):
            raise DatasetError(f"{self.root} is not empty and not a mavframes batch dataset")
        for d in (self.rows, self.parts, self.tmp):
            d.mkdir(parents=True, exist_ok=True)
        if not marker.exists():
            self._write_bytes(marker, json.dumps(settings, sort_keys=True).encode())
        for leftover in self.tmp.iterdir():
            if leftover.is_dir():
                shutil.rmtree(leftover, ignore_errors=True)
            else:
                leftover.unlink(missing_ok=True)

    def committed(self) -> dict[str, str]:
        """``log_id -> "flights" | "error"`` of every committed log."""
        out = {}
        for p in self.parts.glob("*.parquet"):
            log_id, kind, _ = p.name.split(".")
            out[log_id] = kind
        return out

    def known_paths(self) -> dict[str, tuple[int, int, str]]:
        """``path -> (size, mtime_ns, log_id)`` learnt by earlier runs."""
        if not self.paths_cache.exists():
            return {}
        t = pq.read_table(self.paths_cache).to_pydict()
        return {
            p: (s, m, i)
            for p, s, m, i in zip(t["path"], t["size"], t["mtime_ns"], t["log_id"], strict=True)
        }

    def remember_paths(self, known: dict[str, tuple[int, int, str]]) -> None:
        items = sorted(known.items())
        table = pa.table(
            {
                "path": pa.array([p for p, _ in items], pa.string()),
                "size": pa.array([v[0] for _, v in items], pa.int64()),
                "mtime_ns": pa.array([v[1] for _, v in items], pa.int64()),
                "log_id": pa.array([v[2] for _, v in items], pa.string()),
            }
        )
        self.write_table(table, self.paths_cache)

    def catalogue(self, kind: str, schema: pa.Schema) -> Catalogue:
        """The committed parts of one kind (``"flights"`` or ``"error"``), to be compacted.

        Reads the compacted file of the last run and only the parts it lacks (a run that was
        interrupted before compacting), so a dataset of many logs opens quickly.
        """
        target = self.flights if kind == "flights" else self.errors
        ids = {i for i, k in self.committed().items() if k == kind}
        cat = Catalogue(self, kind, schema, target)
        if target.exists():
            base = pq.read_table(target, schema=schema)
            for log_id, rows in _split_by_log(base).items():
                if log_id in ids:
                    cat.tables[log_id] = rows
        for log_id in ids - cat.tables.keys():
            cat.add(log_id)
        return cat

    # -- the workers --------------------------------------------------------------------------
    def part(self, log_id: str, kind: str) -> Path:
        return self.parts / f"{log_id}.{kind}.parquet"

    def commit(self, log_id: str, rows: list[tuple[str, pa.Table]], kind: str, part: pa.Table):
        """Write a log's row files (``(path under rows/, table)``), then its part: the commit.

        The other kind's part of the same log (an error that now reads, say) is removed after.
        """
        for rel, table in rows:
            self.write_table(table, self.rows / rel)
        self.write_table(part, self.part(log_id, kind))
        other = "error" if kind == "flights" else "flights"
        self.part(log_id, other).unlink(missing_ok=True)

    def write_table(self, table: pa.Table, target: Path) -> None:
        """``target`` written atomically: to ``_tmp/`` first, then renamed."""
        tmp = self._tmp_name(target)
        pq.write_table(table, tmp)
        self._publish(tmp, target)

    def _write_bytes(self, target: Path, data: bytes) -> None:
        tmp = self._tmp_name(target)
        tmp.write_bytes(data)
        self._publish(tmp, target)

    def _tmp_name(self, target: Path) -> Path:
        self.tmp.mkdir(parents=True, exist_ok=True)
        return self.tmp / f"{uuid.uuid4().hex}-{target.name}"

    def _publish(self, tmp: Path, target: Path) -> None:
        target.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, target)


def _split_by_log(table: pa.Table) -> dict[str, pa.Table]:
    ids = table["log_id"].to_pylist()
    out: dict[str, list[int]] = {}
    for i, log_id in enumerate(ids):
        out.setdefault(log_id, []).append(i)
    return {k: table.take(v) for k, v in out.items()}


class Catalogue:
    """The rows of every committed part of one kind, kept by the driver and written out whole.

    ``flights.parquet`` is sorted by ``(log_path, sysid, compid)``, ``errors.parquet`` by
    ``log_path``: the same files whatever order the logs were read in.
    """

    def __init__(self, ds: Dataset, kind: str, schema: pa.Schema, target: Path) -> None:
        self.ds, self.kind, self.schema, self.target = ds, kind, schema, target
        self.tables: dict[str, pa.Table] = {}
        self.changed = not target.exists()

    def add(self, log_id: str) -> None:
        """Take the log's part from disk (if it is there)."""
        self.changed = True
        try:
            self.tables[log_id] = pq.read_table(self.ds.part(log_id, self.kind), schema=self.schema)
        except FileNotFoundError:
            self.tables.pop(log_id, None)

    def discard(self, log_id: str) -> None:
        if self.tables.pop(log_id, None) is not None:
            self.changed = True

    def sync(self) -> None:
        """Take the parts committed on disk that were not counted (a run stopped while its
        workers were finishing) and drop the ones that are gone."""
        ids = {i for i, k in self.ds.committed().items() if k == self.kind}
        for log_id in ids - self.tables.keys():
            self.add(log_id)
        for log_id in self.tables.keys() - ids:
            self.discard(log_id)

    def rows(self) -> int:
        return sum(t.num_rows for t in self.tables.values())

    def write(self) -> int:
        """Write the compacted file atomically if anything changed; its row count."""
        if not self.changed:
            return self.rows()
        self.changed = False
        tables = list(self.tables.values())
        table = pa.concat_tables(tables) if tables else self.schema.empty_table()
        keys = ["log_path", "sysid", "compid"] if self.kind == "flights" else ["log_path"]
        if table.num_rows:
            table = table.sort_by([(k, "ascending") for k in keys])
        self.ds.write_table(table, self.target)
        return table.num_rows
