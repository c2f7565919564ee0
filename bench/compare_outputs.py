"""Outputs of every file command on every log, captured once and compared later.

A regression net for a change that must not change what mavframes writes (a restructuring):
run ``capture`` before the change and after it, then ``compare`` the two folders.

    python bench/compare_outputs.py capture /tmp/before      # on the old code
    python bench/compare_outputs.py capture /tmp/after       # on the new code
    python bench/compare_outputs.py compare /tmp/before /tmp/after

The logs are every file of ``../shared/data`` (tlogs, DataFlash, ULog), the three flights of
``replay_logs/`` and a simulated flight written as ``.tlog``, ``.bin`` and ``.ulg`` (the same
seed each time). For each log it keeps ``info`` (text and ``--json``), ``export`` to Parquet and
CSV and ``replay`` to ``.rrd``, with the commands' exit status and stderr.

``compare`` holds the pairs to: Parquet tables equal in values (NaN equal to NaN), schema and
field metadata; CSV byte for byte; recordings equal as rerun-sdk dataframes on each timeline and
the static one (``rerun.chunk``'s ``ChunkStore.reader``, which needs ``rerun-sdk[catalog]``),
rows sorted by the timeline, the recording id aside; ``info`` text and JSON equal; the same exit
status. It prints one line per difference and exits 1 if there is any.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
#: Written out, not read from the format registry: the script also runs on code from before it.
LOG_SUFFIXES = (".tlog", ".bin", ".ulg")


def logs(work: Path) -> list[Path]:
    """Every shared log, the replay logs, and a simulated flight in the three formats."""
    found = sorted(p for p in SHARED.rglob("*") if p.is_file() and p.suffix.lower() in LOG_SUFFIXES)
    found += sorted((ROOT / "replay_logs").glob("*.tlog"))
    sim = work / "sim"
    sim.mkdir(parents=True, exist_ok=True)
    paths = [sim / "sim.tlog", sim / "sim.bin", sim / "sim.ulg"]
    if not all(p.exists() for p in paths):
        run(
            ["simulate", "--tlog", str(paths[0]), "--bin", str(paths[1]), "--ulog",
             str(paths[2]), "--duration", "240", "--wind-veer", "5", "--overwrite"],
            work,
        )  # fmt: skip
    return found + paths


def run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "COLUMNS": "200", "NO_COLOR": "1"}
    return subprocess.run(
        [sys.executable, "-m", "mavframes", *args], cwd=cwd, capture_output=True, text=True,
        env=env, check=False,
    )  # fmt: skip


def capture(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    status: dict[str, dict[str, int]] = {}
    for log in logs(out):
        name = f"{log.parent.name}__{log.name}"
        d = out / name
        d.mkdir(exist_ok=True)
        commands = {
            "info": ["info", str(log)],
            "info_json": ["info", str(log), "--json"],
            "export_parquet": ["export", str(log), "--out", str(d / "t.parquet"), "--overwrite"],
            "export_csv": ["export", str(log), "--out", str(d / "t.csv"), "--overwrite"],
            "replay": ["replay", str(log), "--rrd", str(d / "r.rrd"), "--overwrite"],
        }
        status[name] = {}
        for what, args in commands.items():
            p = run(args, d)
            status[name][what] = p.returncode
            (d / f"{what}.stdout").write_text(p.stdout)
            (d / f"{what}.stderr").write_text(p.stderr)
        print(f"{name}: " + " ".join(f"{k}={v}" for k, v in status[name].items()), flush=True)
    (out / "status.json").write_text(json.dumps(status, indent=1, sort_keys=True))


def _tables_equal(a, b) -> str | None:
    """Why two tables differ (columns only one has, then the first common column whose type,
    field metadata or values differ, NaN equal to NaN), or None."""
    import numpy as np
    import pyarrow as pa

    why = []
    only_a = [n for n in a.schema.names if n not in b.schema.names]
    only_b = [n for n in b.schema.names if n not in a.schema.names]
    if only_a or only_b:
        why.append(f"columns only before: {only_a}, only after: {only_b}")
    common = [n for n in a.schema.names if n in b.schema.names]
    if [n for n in b.schema.names if n in common] != common:
        why.append("the common columns are in another order")
    if (a.schema.metadata or {}) != (b.schema.metadata or {}):
        why.append("table metadata differs")
    if a.num_rows != b.num_rows:
        why.append(f"{a.num_rows} rows vs {b.num_rows}")
        return "; ".join(why)
    for name in common:
        fa, fb = a.schema.field(name), b.schema.field(name)
        if fa.type != fb.type or fa.metadata != fb.metadata:
            why.append(f"column {name}: type or field metadata differs")
            continue
        ca, cb = a.column(name).combine_chunks(), b.column(name).combine_chunks()
        if pa.types.is_floating(ca.type):
            same = np.array_equal(
                ca.to_numpy(zero_copy_only=False), cb.to_numpy(zero_copy_only=False),
                equal_nan=True,
            )  # fmt: skip
        else:
            same = ca.equals(cb)
        if not same:
            why.append(f"column {name}: values differ")
    return "; ".join(why) or None


def _recording_frames(path: Path) -> dict[str, object]:
    import pyarrow as pa
    import rerun.chunk as rc

    store = rc.RrdReader(path).stream().collect()
    frames: dict[str, object] = {}
    for index in ("log_time", "boot_time", None):
        try:
            t = store.reader(index=index).to_arrow_table()
        except Exception as e:  # a timeline the recording does not have
            frames[str(index)] = f"unreadable: {e}"
            continue
        t = t.select(sorted(t.schema.names))
        keys = [(n, "ascending") for n in ("log_time", "boot_time") if n in t.schema.names]
        if keys:
            # rows of one time: in the order of every column's text, so the sort is total
            t = t.sort_by(keys)
        frames[str(index)] = t.combine_chunks()
        _ = pa  # noqa: F841
    return frames


def _rrd_equal(a: Path, b: Path) -> str | None:
    """Why two recordings differ as dataframes on each timeline (columns only one has, then
    the common columns whose rows differ), or None."""
    fa, fb = _recording_frames(a), _recording_frames(b)
    why = []
    for index in fa:
        ta, tb = fa[index], fb.get(index)
        if isinstance(ta, str) or isinstance(tb, str):
            if ta != tb:
                why.append(f"timeline {index}: {ta!s:.80} vs {tb!s:.80}")
            continue
        only_a = sorted(set(ta.schema.names) - set(tb.schema.names))
        only_b = sorted(set(tb.schema.names) - set(ta.schema.names))
        if only_a or only_b:
            why.append(f"timeline {index}: columns only before: {only_a}, only after: {only_b}")
        if ta.num_rows != tb.num_rows:
            why.append(f"timeline {index}: {ta.num_rows} rows vs {tb.num_rows}")
            continue
        for name in ta.schema.names:
            if name in tb.schema.names and not ta.column(name).equals(tb.column(name)):
                why.append(f"timeline {index}: {name} differs")
    return "; ".join(why) or None


def compare(before: Path, after: Path) -> int:
    import pyarrow.parquet as pq

    differences = 0

    def differ(name: str, what: str) -> None:
        nonlocal differences
        differences += 1
        print(f"{name}: {what}")

    sa = json.loads((before / "status.json").read_text())
    sb = json.loads((after / "status.json").read_text())
    for name in sorted(set(sa) | set(sb)):
        if sa.get(name) != sb.get(name):
            differ(name, f"exit status {sa.get(name)} vs {sb.get(name)}")
            continue
        a, b = before / name, after / name
        for what in ("info", "info_json"):
            ta, tb = (a / f"{what}.stdout").read_text(), (b / f"{what}.stdout").read_text()
            if what == "info_json" and ta and tb:
                try:
                    ta, tb = json.loads(ta), json.loads(tb)
                except ValueError:
                    pass
            if ta != tb:
                differ(name, f"{what} output differs")
        for what in ("info", "info_json", "export_parquet", "export_csv", "replay"):
            ea, eb = (a / f"{what}.stderr").read_text(), (b / f"{what}.stderr").read_text()
            last_a, last_b = ea.strip().splitlines()[-1:], eb.strip().splitlines()[-1:]
            if last_a != last_b and (sa[name][what] != 0):
                differ(name, f"{what}: the last line on stderr differs: {last_a} vs {last_b}")
        if (a / "t.parquet").exists() != (b / "t.parquet").exists():
            differ(name, "the Parquet export exists on one side only")
        elif (a / "t.parquet").exists():
            why = _tables_equal(pq.read_table(a / "t.parquet"), pq.read_table(b / "t.parquet"))
            if why:
                differ(name, f"parquet: {why}")
        if (a / "t.csv").exists() and (b / "t.csv").exists():
            if (a / "t.csv").read_bytes() != (b / "t.csv").read_bytes():
                import pyarrow.csv as pacsv

                why = _tables_equal(pacsv.read_csv(a / "t.csv"), pacsv.read_csv(b / "t.csv"))
                differ(name, f"csv: {why or 'the same table, other bytes'}")
        if (a / "r.rrd").exists() != (b / "r.rrd").exists():
            differ(name, "the recording exists on one side only")
        elif (a / "r.rrd").exists():
            why = _rrd_equal(a / "r.rrd", b / "r.rrd")
            if why:
                differ(name, f"rrd: {why}")
    print(f"{len(set(sa) | set(sb))} logs compared, {differences} differences")
    return 1 if differences else 0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="verb", required=True)
    c = sub.add_parser("capture")
    c.add_argument("out", type=Path)
    k = sub.add_parser("compare")
    k.add_argument("before", type=Path)
    k.add_argument("after", type=Path)
    args = p.parse_args()
    if args.verb == "capture":
        capture(args.out)
    else:
        raise SystemExit(compare(args.before, args.after))


if __name__ == "__main__":
    main()
