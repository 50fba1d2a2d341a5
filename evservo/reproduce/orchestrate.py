"""Run every experiment, then the benchmarks, then write the report.

1. The experiments' plans run together on the sweep engine (:func:`evservo.runs.plans.run_plans`, a
   Dask LocalCluster of ``jobs`` worker processes, opened only when something must run): the sudden
   start's and the map's λ sweeps and grids as sweep-engine runs, kept in the result store
   ``OUT/runs/`` (records, traces, ``results.parquet``) under their fingerprint and reused by the next
   report over the same ``OUT``, so that a repeated report runs only what changed; figures 4–5, 8
   and 10 and the real recordings as tasks, run every time.
2. The benchmarks run alone afterwards, one step at a time, so none of our own processes competes
   with what they time.
3. Each section turns its raw results into figures, tables and a results dict; :mod:`.report`
   writes ``index.md`` and ``results.json``.
"""

from __future__ import annotations

import shlex
import time
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path

from ..runs.engine import DASHBOARD_ADDRESS
from ..runs.gains import DEFAULT_RULE
from ..runs.plans import run_plans
from ..runs.spec import RunSpec
from ..runs.store import SweepStore, make_row
from . import (
    benchmarks_report,
    crossover,
    crossover_report,
    fig8,
    fig10,
    figs45,
    real_recording,
    report,
    sudden_start,
    sudden_start_report,
)
from .params import params_for, with_stability_rule
from .sections import SECTION_NAMES

SECTIONS = SECTION_NAMES
"""Section names, in the report's order (``--only`` takes a comma-separated subset)."""
STORE_DIR = "runs"
"""The report's result store, under its ``OUT``: a sweep folder (:mod:`evservo.runs.store`)."""


def command_line(
    out: Path,
    quick: bool,
    jobs: int,
    only: tuple[str, ...] | None,
    stability_rule: str = DEFAULT_RULE,
    map_seeds: tuple[int, ...] | None = None,
) -> str:
    parts = ["evservo", "reproduce", "--out", str(out)]
    if quick:
        parts.append("--quick")
    parts += ["--jobs", str(jobs)]
    if only:
        parts += ["--only", ",".join(only)]
    if stability_rule != DEFAULT_RULE:
        parts += ["--stability-rule", stability_rule]
    if map_seeds is not None:
        parts += ["--map-seeds", ",".join(str(s) for s in map_seeds)]
    return shlex.join(parts)


def reproduce(
    out: Path | str = "report",
    quick: bool = False,
    jobs: int = 2,
    only: tuple[str, ...] | None = None,
    progress: bool = True,
    dashboard_address: str = DASHBOARD_ADDRESS,
    stability_rule: str | None = None,
    map_seeds: tuple[int, ...] | None = None,
) -> dict:
    """Run the chosen sections (all by default) and write ``out/index.md``, ``out/results.json`` and the PNGs.
    ``map_seeds``: the seeds of the crossover section's sweeps and map (None: the params').

    Returns the results dict (as written). Raises ``ValueError`` for an unknown section or ``jobs < 1``.
    """
    from tqdm import tqdm

    chosen = tuple(SECTIONS if not only else only)
    bad = [s for s in chosen if s not in SECTIONS]
    if bad:
        raise ValueError(f"--only takes a comma-separated subset of {', '.join(SECTIONS)}; unknown: {', '.join(bad)}")
    if not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"--jobs must be an integer >= 1 (worker processes; this machine has 2 cores), got {jobs!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    p = params_for(quick)
    if stability_rule is not None:
        p = with_stability_rule(p, stability_rule)
    if map_seeds is not None:
        p = replace(p, crossover=replace(p.crossover, seeds=tuple(map_seeds)))
    cmd = command_line(out, quick, jobs, tuple(only) if only else None, p.crossover.stability_rule, map_seeds)
    started = datetime.now(timezone.utc).isoformat(timespec="seconds")
    meta = {
        "command": cmd,
        "quick": quick,
        "jobs": jobs,
        "sections": list(chosen),
        "started": started,
        "machine": report.machine(),
        "commit": report.git_commit(),
    }
    t0 = time.perf_counter()
    plans = {}
    if "figs45" in chosen:
        plans["figs45"] = figs45.plan(p.figs45)
    if "fig8" in chosen:
        plans["fig8"] = fig8.plan(p.fig8)
    if "fig10" in chosen:
        plans["fig10"] = fig10.plan(p.fig10)
    if "sudden_start" in chosen:
        plans["sudden_start"] = sudden_start.plan(p.sudden_start)
    if "crossover" in chosen:
        plans["crossover"] = crossover.plan(p.crossover)
    if "real_recording" in chosen:
        plans["real_recording"] = real_recording.plan(p.real_recording, out)
    bench_steps = benchmarks_report.STEPS if "benchmarks" in chosen else ()
    job_wall: dict[str, float] = {}
    store = SweepStore(out / STORE_DIR)
    rows: dict[str, dict] = {}
    fresh, reused, tasks = set(), set(), []
    with tqdm(
        total=len(bench_steps), unit="job", desc="evservo reproduce", disable=not progress, dynamic_ncols=True
    ) as bar:

        def submitted(n: int) -> None:
            bar.total += n
            bar.refresh()

        def done(plan: str, item, result, stored: bool, wall_s: float) -> None:
            if isinstance(item, RunSpec):
                rows.setdefault(item.key, make_row(item.params, result))
                if stored:
                    if item.key not in fresh:
                        reused.add(item.key)
                    return
                if item.key in fresh:
                    return  # a run that two plans asked for at once: it ran once
                fresh.add(item.key)
            else:
                tasks.append(item.key)
            job_wall[plan] = job_wall.get(plan, 0.0) + wall_s
            bar.set_postfix_str(f"{plan}: {item.key}"[:48])
            bar.update()

        raw = run_plans(
            plans, store, workers=jobs, dashboard_address=dashboard_address, on_submit=submitted, on_done=done
        )
        if rows:
            store.write_table(list(rows.values()))
        measured = {}
        for step in bench_steps:
            bar.set_postfix_str(f"benchmark: {step}")
            s0 = time.perf_counter()
            measured[step] = benchmarks_report.measure(p.benchmarks, step)
            job_wall["benchmarks"] = job_wall.get("benchmarks", 0.0) + time.perf_counter() - s0
            bar.update()
    results: dict = {"params": p.as_dict()}
    sections = []
    finishers = {
        "figs45": lambda: figs45.finish(raw["figs45"], out, cmd),
        "fig8": lambda: fig8.finish(raw["fig8"], out, cmd),
        "fig10": lambda: fig10.finish(raw["fig10"], out, cmd),
        "sudden_start": lambda: sudden_start_report.finish(p.sudden_start, raw["sudden_start"], out, cmd),
        "crossover": lambda: crossover_report.finish(p.crossover, raw["crossover"], out, cmd),
        "real_recording": lambda: real_recording.finish(p.real_recording, raw["real_recording"], out, cmd),
        "benchmarks": lambda: benchmarks_report.finish(p.benchmarks, measured, out, cmd),
    }
    for name in SECTIONS:
        if name in chosen:
            res, md = finishers[name]()
            results[name] = res
            sections.append(md)
    if "benchmarks" in results:
        results["benchmarks"]["headline"] = benchmarks_report.headline(results["benchmarks"])
    meta["wall_time_s"] = time.perf_counter() - t0
    meta["section_wall_s"] = job_wall
    meta["runs"] = {
        "store": str(store.dir),
        "runs": len(rows),
        "reused": len(reused),
        "ran": len(fresh),
        "tasks": len(tasks),
    }
    report.write(out, meta, sections, results)
    return results
