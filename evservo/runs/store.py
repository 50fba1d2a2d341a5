"""A sweep's folder: one record per finished run, optional traces, and the results table.

    DIR/records/<key>.json   one per finished run (written atomically when it finishes): its key,
                             grid values and seed, status ("ok" or "failed"), error, the whole
                             summary, the worker that ran it, evservo's version
    DIR/traces/<key>.npz     its per-step trace (``--traces``)
    DIR/results.parquet      one row per run of the sweep (rebuilt atomically from the records)
    DIR/results.csv          the same table as CSV
    DIR/sweep.json           what the sweep was: scenario, grid keys, seeds, counts

A row holds the run's key, status, every grid key and the seed, then the summary's figures: scalars
as they are, nested dicts flattened with dots (``timing_s.render_dvs``), lists as JSON strings; a
failed run has its ``error`` and empty figures. The records are the truth: an interrupted sweep
keeps every run it finished, and the next one rebuilds the table from them.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_write, remove_stale_partials_in

log = logging.getLogger(__name__)

TABLE_NAMES = ("results.parquet", "results.csv")
LOCK_NAME = ".sweep.lock"
"""The file a running sweep holds locked (``flock``) in its folder: a second sweep on the same folder is refused."""
LEAD_COLUMNS = ("key", "status")
TAIL_COLUMNS = ("error", "worker")


def flatten(summary: dict, prefix: str = "") -> dict:
    """A summary's figures as table cells: scalars kept, dicts flattened (``a.b``), lists as JSON."""
    out = {}
    for k, v in summary.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, name + "."))
        elif isinstance(v, (list, tuple)):
            out[name] = json.dumps(v)
        else:
            out[name] = v
    return out


def _cell(v):
    """A grid value as a cell: a list (e.g. a camera start) as JSON, else itself."""
    return json.dumps(v) if isinstance(v, (list, tuple)) else v


def make_row(params: dict, record: dict) -> dict:
    """The table row of one run: key, status, grid values and seed (they win over equally named
    summary keys, which hold the same inputs), the summary's figures, the error and the worker."""
    row = {"key": record["key"], "status": record["status"]}
    row.update({k: _cell(v) for k, v in params.items()})
    for k, v in flatten(record.get("summary") or {}).items():
        row.setdefault(k, v)
    row["error"] = record.get("error")
    row["worker"] = record.get("worker")
    return row


@contextmanager
def sweep_lock(out_dir: Path | str) -> Iterator[Path]:
    """Hold ``DIR/.sweep.lock`` locked while inside; a ``ValueError`` naming the other sweep's process when it
    is held already (two sweeps on one folder would compute every run twice). The kernel drops the lock when
    the holder ends, however it ends: no stale lock after a kill."""
    import fcntl

    out = Path(out_dir)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            raise ValueError(
                f"--out {out}: another sweep (process {holder}) is running on this folder; wait for it to "
                "finish (then this one reuses its runs) or give another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield path
    finally:
        os.close(fd)  # releases the lock
        if created and os.listdir(out) == [LOCK_NAME]:  # refused before writing anything: leave no folder
            path.unlink(missing_ok=True)
            out.rmdir()


def record_problem(rec, key: str) -> str | None:
    """What makes ``rec`` not a record of run ``key`` as :meth:`SweepStore.save` writes it, or None."""
    if isinstance(rec, Exception):
        return f"unreadable: {str(rec).splitlines()[0] if str(rec) else type(rec).__name__}"
    if not isinstance(rec, dict):
        return f"a JSON {type(rec).__name__}, not an object"
    if rec.get("key") != key:
        return f"its key is {rec.get('key')!r}"
    if rec.get("status") not in ("ok", "failed"):
        return f"its status is {rec.get('status')!r}, not 'ok' or 'failed'"
    if rec["status"] == "ok" and not isinstance(rec.get("summary"), dict):
        return f"its summary is a {type(rec.get('summary')).__name__}, not an object"
    if not isinstance(rec.get("params", {}), dict):
        return "its params are not an object"
    return None


class SweepStore:
    """The folder ``out_dir`` of a sweep (created if needed)."""

    def __init__(self, out_dir: Path | str) -> None:
        self.dir = Path(out_dir)
        if self.dir.exists() and not self.dir.is_dir():
            raise ValueError(f"--out {self.dir} exists and is not a directory; give a directory")
        self.records = self.dir / "records"
        self.traces = self.dir / "traces"
        for sub in (self.records, self.traces):
            if os.path.lexists(sub) and not sub.is_dir():
                raise ValueError(
                    f"--out {self.dir}: {sub} is not a directory (the sweep keeps its {sub.name} there); "
                    "move it away or give another --out"
                )
        self.records.mkdir(parents=True, exist_ok=True)
        for sub in (self.records, self.traces):  # what a killed sweep was writing: never finished
            remove_stale_partials_in(sub)

    def record(self, key: str) -> dict | None:
        """The stored record of run ``key``, or None when it must run again: absent, unreadable, or not of
        the shape :meth:`save` writes (a warning names the file and what is wrong)."""
        path = self.records / f"{key}.json"
        try:
            rec = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None
        except (OSError, ValueError) as exc:
            rec = exc
        why = record_problem(rec, key)
        if why is not None:
            log.warning("sweep: %s is not a record of run %s (%s); the run goes again", path, key, why)
            return None
        return rec

    def finished(self, key: str, traces: bool) -> dict | None:
        """The record of run ``key`` when it finished without error (and, with ``traces``, its
        trace is there); None when it must run (again)."""
        rec = self.record(key)
        if rec is None or rec.get("status") != "ok":
            return None
        if traces and not (self.traces / f"{key}.npz").is_file():
            return None
        return rec

    def save(self, record: dict, trace: dict | None = None) -> None:
        """Write one run's record (and trace) atomically; the trace first, so a record never points
        at a trace that is not there."""
        key = record["key"]
        if trace is not None:
            self.traces.mkdir(exist_ok=True)
            with atomic_write(self.traces / f"{key}.npz", suffix=".npz") as tmp:
                np.savez_compressed(tmp, **trace)
        with atomic_write(self.records / f"{key}.json") as tmp:
            tmp.write_text(json.dumps(record, indent=1, default=_jsonable) + "\n", encoding="utf-8")

    def write_manifest(self, manifest: dict) -> Path:
        path = self.dir / "sweep.json"
        with atomic_write(path) as tmp:
            tmp.write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
        return path

    def write_table(self, rows: list[dict]) -> list[Path]:
        """``results.parquet`` and ``results.csv`` of ``rows``, each atomically; columns in first-seen
        order with key and status first and error and worker last."""
        import pyarrow as pa
        import pyarrow.csv as pacsv
        import pyarrow.parquet as pq

        names = list(LEAD_COLUMNS)
        for row in rows:
            names += [k for k in row if k not in names and k not in TAIL_COLUMNS]
        names += list(TAIL_COLUMNS)
        table = pa.table({n: _column([row.get(n) for row in rows]) for n in names})
        parquet, csv = (self.dir / n for n in TABLE_NAMES)
        with atomic_write(parquet, suffix=".parquet") as tmp:
            pq.write_table(table, tmp)
        with atomic_write(csv, suffix=".csv") as tmp:
            pacsv.write_csv(table, tmp)
        return [parquet, csv]


def _jsonable(value):
    """numpy scalars and arrays in a summary, as JSON numbers and lists."""
    if isinstance(value, (np.generic, np.ndarray)):
        return value.tolist()
    raise TypeError(f"a run's summary holds a {type(value).__name__}, which JSON cannot store")


def _column(values: list):
    """One Arrow column; values of mixed kinds (a figure that is a number in one run and a string in
    another) are stored as JSON text rather than refused."""
    import pyarrow as pa

    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return pa.array([None if v is None else json.dumps(v) for v in values])


def read_table(out_dir: Path | str) -> list[dict]:
    """The rows of ``DIR/results.parquet`` as dicts (``ValueError`` when it is missing)."""
    import pyarrow.parquet as pq

    path = Path(out_dir) / TABLE_NAMES[0]
    if not path.is_file():
        raise ValueError(f"{path} does not exist; run `evservo sweep GRID.toml --out {out_dir}` first")
    return pq.read_table(path).to_pylist()
