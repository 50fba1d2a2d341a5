"""Sweeps: a grid of closed-loop runs on Dask, one task per run, cached, with one results table.

:func:`plan_runs` expands a :class:`~evservo.runs.grid.Grid` into :class:`RunSpec` s: each grid point
and seed resolved into a Scenario (:mod:`evservo.runs.resolve`; every value is checked here, before
any run starts) and keyed by :func:`evservo.runs.fingerprint.run_key` (:func:`evservo.runs.spec.run_spec`, which the
report's sections call too). :func:`run_sweep` skips the runs whose record says they finished,
submits the others as Dask tasks calling :func:`execute_run` (the same :func:`evservo.runs.run_scenario`
that ``evservo run`` calls) through :func:`evservo.runs.plans.run_plans`, and writes each run's
record as its result arrives (:class:`~evservo.runs.store.SweepStore`). A run that raises is a row
with its error; a worker that dies has its tasks run again on another by the Dask scheduler (its
``allowed-failures``); only a task Dask gives up on becomes a failed row too.
"""

from __future__ import annotations

import time
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path

from .engine import CONNECT_TIMEOUT_S, DASHBOARD_ADDRESS, check_workers, dashboard_link, dask_client
from .fingerprint import package_version
from .grid import Grid
from .plans import run_plans
from .resolve import ScenarioSource
from .spec import RunSpec, execute_run, run_spec
from .store import SweepStore, make_row

__all__ = ["TIMING_KEYS", "RunSpec", "SweepResult", "execute_run", "plan_runs", "run_spec", "run_sweep"]

TIMING_KEYS = ("wall_time_s", "rtf", "rtf_steps_only", "timing_s", "wall_in_steps_s")
"""Summary keys that measure wall-clock time: they differ between any two runs of one configuration."""
TABLE_EVERY_S = 30.0
"""How often (s) the results table is rebuilt while a sweep runs; the records are written at once."""


@dataclass(frozen=True)
class SweepResult:
    """What a sweep did: ``rows`` in grid order (one per run finished now or before), how many runs
    there are, ``ran`` now (``failed`` of them raised), ``cached`` from earlier, wall seconds."""

    out_dir: Path
    rows: list[dict]
    total: int
    ran: int
    cached: int
    failed: int
    wall_time_s: float
    tables: list[Path] = field(default_factory=list)

    @property
    def finished(self) -> int:
        """Runs completed without error in this invocation."""
        return self.ran - self.failed


def plan_runs(grid: Grid, traces: bool = False) -> list[RunSpec]:
    """Every run of ``grid``, resolved and keyed; ``ValueError`` naming the key for any bad value."""
    version = package_version()
    source = ScenarioSource(grid.scenario)
    for key in (*grid.fixed, *grid.keys):
        source.resolve(key)  # unknown keys first, before any value is tried
    specs: list[RunSpec] = []
    seen: dict[str, dict] = {}
    for point in grid.points():
        for seed in grid.seeds or (None,):
            scenario, speed = source.build(point, grid.duration_s, seed)
            params = {**point, "seed": scenario.seed}
            spec = run_spec(scenario, params, speed, traces=traces, version=version)
            if spec.key in seen:
                raise ValueError(f"grid points {seen[spec.key]} and {params} resolve to the same run; remove one")
            seen[spec.key] = params
            specs.append(spec)
    return specs


def _execute(client, specs, todo, store, rows, progress: bool, table_every_s: float) -> int:
    """Run ``todo`` (indices into ``specs``) on ``client`` as one plan of :func:`evservo.runs.plans.run_plans`
    (every one of them: the caller has left out the cached ones), each record stored and its row
    made as it arrives; the failed count."""
    from tqdm import tqdm

    index = {specs[i].key: i for i in todo}
    count = {"failed": 0, "last": time.monotonic()}

    def plan():
        yield [specs[i] for i in todo]

    with tqdm(total=len(todo), unit="run", desc="sweep", disable=not progress, dynamic_ncols=True) as bar:

        def done(_plan, spec, record, _stored, _wall_s) -> None:
            i = index[spec.key]
            rows[i] = make_row(spec.params, record)
            count["failed"] += record["status"] != "ok"
            bar.set_postfix_str(f"failed {count['failed']}", refresh=False)
            bar.update()
            if time.monotonic() - count["last"] > table_every_s:
                store.write_table([rows[k] for k in sorted(rows)])
                count["last"] = time.monotonic()

        run_plans({"sweep": plan()}, store, client=client, force=True, failures="record", on_done=done)
    return count["failed"]


def run_sweep(
    grid: Grid,
    out_dir: Path | str,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client=None,
    traces: bool = False,
    force: bool = False,
    progress: bool = True,
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
    dashboard_address: str = DASHBOARD_ADDRESS,
    table_every_s: float = TABLE_EVERY_S,
    echo=print,
) -> SweepResult:
    """Run every run of ``grid`` not finished before in ``out_dir`` (all with ``force``) on Dask:
    ``client`` if given, else :func:`evservo.runs.engine.dask_client` (``workers`` local processes or
    the ``scheduler`` address). Writes the records, ``results.parquet``/``.csv`` and ``sweep.json``
    (the table also when interrupted); ``echo`` gets the one-line messages."""
    specs = plan_runs(grid, traces)
    store = SweepStore(out_dir)
    rows: dict[int, dict] = {}
    for i, spec in enumerate(specs):
        rec = None if force else store.finished(spec.key, traces)
        if rec is not None:
            rows[i] = make_row(spec.params, rec)
    todo = [i for i in range(len(specs)) if i not in rows]
    n_seeds = len(grid.seeds or (None,))
    echo(
        f"sweep: {len(specs)} runs ({len(specs) // n_seeds} grid points × {n_seeds} seeds); "
        f"{len(rows)} cached in {store.dir}, {len(todo)} to run"
    )
    manifest = {
        "scenario": grid.scenario if isinstance(grid.scenario, str) else grid.scenario.name,
        "duration_s": grid.duration_s,
        "seeds": list(grid.seeds or []),
        "grid": {k: list(v) for k, v in grid.axes.items()},
        "fixed": grid.fixed,
        "keys": list(grid.keys),
        "runs": len(specs),
        "version": specs[0].version if specs else None,
    }
    store.write_manifest(manifest)  # before any run: an interrupted sweep can be plotted too
    t0, failed = time.perf_counter(), 0
    try:
        if todo:
            engine = dask_client(workers, scheduler, connect_timeout_s, dashboard_address)
            where = nullcontext(client) if client is not None else engine
            with where as c:
                if client is not None:
                    check_workers(c)
                link = dashboard_link(c)
                if link:
                    echo(f"dashboard: {link}")
                failed = _execute(c, specs, todo, store, rows, progress, table_every_s)
    finally:
        # a record stored just before an interrupt may not have reached ``done``: the table holds
        # every record on disk, so that a resumed sweep and the table agree
        for i in todo:
            if i not in rows and (rec := store.finished(specs[i].key, traces)) is not None:
                rows[i] = make_row(specs[i].params, rec)
        tables = store.write_table([rows[k] for k in sorted(rows)])
    wall = time.perf_counter() - t0
    result = SweepResult(
        store.dir, [rows[k] for k in sorted(rows)], len(specs), len(todo), len(specs) - len(todo), failed, wall, tables
    )
    store.write_manifest(manifest | {"finished": result.finished, "cached": result.cached, "failed": failed})
    echo(
        f"sweep: {result.total} runs: {result.finished} finished, {result.cached} cached, {failed} failed "
        f"in {wall:.1f} s; table {tables[0]}"
    )
    bad = [r for r in result.rows if r["status"] != "ok"]
    for row in bad[:5]:
        echo(f"  failed {row['key']}: {row['error']} (traceback in {store.records / (row['key'] + '.json')})")
    if len(bad) > 5:
        echo(f"  … and {len(bad) - 5} more failed runs (status = failed in the table)")
    return result
