"""Reading recordings back: the chunks of a .rrd by entity and component, with rerun-sdk's own
``rerun.chunk.RrdReader`` (no viewer), as NumPy arrays and Python values."""

from __future__ import annotations

import warnings
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa


def _index_values(batch: pa.RecordBatch, name: str) -> np.ndarray | None:
    if name not in batch.schema.names:
        return None
    return batch.column(name).cast(pa.int64()).to_numpy(zero_copy_only=False)


@dataclass
class Column:
    """One component of one entity over time: list cells ordered by log_time."""

    cells: list  # per row: list of values (a batch) or None
    log_time_ns: np.ndarray  # (rows,) int64
    boot_time_ns: np.ndarray  # (rows,) int64, -1 where the row has no boot_time

    def __len__(self) -> int:
        return len(self.cells)

    def values(self) -> np.ndarray:
        """Rows of one-element batches as an array ``(rows, ...)`` (empty batches dropped)."""
        return np.asarray([c[0] for c in self.cells if c], dtype=np.float64)


class Recording:
    """The chunks of a .rrd, read with rerun-sdk, by entity and component.

    ``blueprints`` holds one dict per blueprint store: entity -> component -> last value.
    """

    def __init__(self, path: Path, *, footer: bool = True) -> None:
        from rerun.chunk import RrdReader

        self.path = path
        with warnings.catch_warnings():
            if not footer:  # e.g. what the rerun executable saves: no footer, a known warning
                warnings.filterwarnings("ignore", message="RRD file has no footer")
            reader = RrdReader(path)
        self.recordings = reader.recordings()
        if footer:
            reader.store()  # reads the footer's manifest: raises if the file has no footer
        self.static: dict[str, dict[str, list]] = defaultdict(dict)
        self._temporal: dict[str, list[pa.RecordBatch]] = defaultdict(list)
        self.timelines: set[str] = set()
        for chunk in reader.stream():
            batch = chunk.to_record_batch()
            if chunk.is_static:
                for name in batch.schema.names:
                    if ":" in name:
                        self.static[chunk.entity_path][name] = batch.column(name).to_pylist()[-1]
            else:
                self.timelines.update(chunk.timeline_names)
                self._temporal[chunk.entity_path].append(batch)
        self.blueprints: list[dict[str, dict[str, object]]] = []
        for bp in reader.blueprints():
            store: dict[str, dict[str, object]] = defaultdict(dict)
            for chunk in reader.stream(store=bp):
                batch = chunk.to_record_batch()
                for name in batch.schema.names:
                    if ":" in name:
                        store[chunk.entity_path][name] = batch.column(name).to_pylist()[-1]
            self.blueprints.append(dict(store))

    def views(self) -> list[dict[str, object]]:
        """The views of every blueprint: class, name, origin, contents query, and the store."""
        out = []
        for store in self.blueprints:
            for entity, comps in store.items():
                if "ViewBlueprint:class_identifier" in comps:
                    contents = store.get(f"{entity}/ViewContents", {})
                    out.append(
                        {
                            "entity": entity,
                            "class": comps["ViewBlueprint:class_identifier"][0],
                            "name": comps["ViewBlueprint:display_name"][0],
                            "origin": comps["ViewBlueprint:space_origin"][0],
                            "contents": contents.get("ViewContents:query"),
                            "store": store,
                        }
                    )
        return out

    @property
    def entities(self) -> set[str]:
        return set(self.static) | set(self._temporal)

    def temporal_components(self) -> dict[str, set[str]]:
        """Entity -> the components it has on a timeline."""
        out: dict[str, set[str]] = defaultdict(set)
        for entity, batches in self._temporal.items():
            for batch in batches:
                out[entity].update(n for n in batch.schema.names if ":" in n)
        return dict(out)

    def column(self, entity: str, component: str) -> Column:
        """Every row of ``component`` at ``entity``, sorted by log_time (then boot_time)."""
        cells: list = []
        log_t: list[np.ndarray] = []
        boot_t: list[np.ndarray] = []
        for batch in self._temporal.get(entity, []):
            if component not in batch.schema.names:
                continue
            col = batch.column(component).to_pylist()
            keep = np.array([c is not None for c in col], dtype=bool)
            cells += [c for c in col if c is not None]
            lt = _index_values(batch, "log_time")
            bt = _index_values(batch, "boot_time")
            n = len(col)
            log_t.append((lt if lt is not None else np.full(n, -1))[keep])
            boot_t.append((bt if bt is not None else np.full(n, -1))[keep])
        if not cells:
            return Column([], np.empty(0, np.int64), np.empty(0, np.int64))
        lt_all, bt_all = np.concatenate(log_t), np.concatenate(boot_t)
        order = np.lexsort((bt_all, lt_all))
        return Column([cells[i] for i in order], lt_all[order], bt_all[order])


def rows_saved(path: Path, entity: str, component: str = "Transform3D:quaternion") -> int:
    """Rows of ``entity`` a receiver has saved in ``path`` so far (0 while it is not readable):
    what a test waits on instead of pausing while a viewer writes what it received."""
    try:
        return len(Recording(Path(path), footer=False).column(entity, component))
    except Exception:  # not written yet, or a chunk still being written
        return 0
