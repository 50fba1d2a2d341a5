"""The sweep engine's speed: ``evservo bench sweep [--duration S] [--speeds 0.2,0.3,0.4,0.5] [--workers 1,2]``.

On a fixed grid (the sudden start, modes events and classical × ``--speeds``, seed 0, ``--duration``
simulated s per run), in one process and one sitting:

1. the bare cost: each run as a plain :func:`evservo.runs.run_scenario` call here, one after the
   other (after a warm-up run);
2. for each worker count: a fresh LocalCluster (its start-up timed apart), every worker warmed up
   (imports, numba's cached kernels), then the whole sweep through :func:`evservo.runs.run_sweep`
   (``force``: nothing cached) — runs per minute, and the scaling ratio against one worker;
3. the engine's overhead per run, two ways: (one-worker sweep wall − bare total) / runs, as asked;
   and (one-worker sweep wall − the runs' own wall inside their tasks) / runs, the time spent
   outside ``run_scenario`` (submission, pickling the Scenario and the result, scheduling, the
   records and the table), which does not move when other users slow the runs themselves down.

Inside each task the run's own wall time is kept (``wall_time_s`` of its summary): when two
workers share two cores with anything else, a run's own time grows, and the ratio shows it.
The machine may be shared: the 1-minute load average is printed before and after. Figures are
printed, never asserted.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

from ..loop import builtin
from ..runs.engine import dask_client, local_worker_count
from ..runs.grid import Grid
from ..runs.run import run_scenario
from ..runs.sweep import plan_runs, run_sweep


def _numbers(text: str, kind=float) -> list:
    try:
        values = [kind(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not values or any(v <= 0 for v in values):
        raise argparse.ArgumentTypeError(f"expected numbers > 0, got {text!r}")
    return values


def bench_grid(duration_s: float, speeds_m_s: list[float]) -> Grid:
    """The benchmark's fixed grid: modes events and classical × ``speeds_m_s`` (m/s), seed 0."""
    return Grid(
        "sudden-start",
        axes={"mode": ["events", "classical"], "speed_m_s": list(speeds_m_s)},
        seeds=(0,),
        duration_s=duration_s,
    )


def _warm() -> float:
    """Run on every worker before timing: imports and a 0.05 s run (s it took)."""
    t0 = time.perf_counter()
    run_scenario(builtin("sudden-start"), duration_s=0.05)
    return time.perf_counter() - t0


def measure_sweep(duration_s: float, speeds_m_s: list[float], workers: list[int]) -> dict:
    """The figures of the module docstring, as a dict (seconds, runs per minute, ratios)."""
    grid = bench_grid(duration_s, speeds_m_s)
    specs = plan_runs(grid)
    out: dict = {"runs": len(specs), "duration_s": duration_s, "cores": local_worker_count()}
    out["load_before"] = os.getloadavg()[0]
    _warm()
    t0 = time.perf_counter()
    for spec in specs:
        run_scenario(spec.scenario, speed_m_s=spec.speed_m_s)
    out["bare_wall_s"] = time.perf_counter() - t0
    out["sweeps"] = []
    for n in workers:
        s0 = time.perf_counter()
        with dask_client(workers=n) as client:
            started = time.perf_counter() - s0
            client.run(_warm)
            with tempfile.TemporaryDirectory(prefix="evservo-bench-sweep-") as tmp:
                t0 = time.perf_counter()
                res = run_sweep(grid, tmp, client=client, force=True, progress=False, echo=lambda _: None)
                wall = time.perf_counter() - t0
        in_tasks = sum(r["wall_time_s"] for r in res.rows if r["status"] == "ok")
        out["sweeps"].append(
            {
                "workers": n,
                "cluster_start_s": started,
                "wall_s": wall,
                "runs_per_min": 60.0 * len(specs) / wall,
                "mean_run_wall_in_task_s": in_tasks / len(specs),
                "failed": res.failed,
            }
        )
    base = next((s for s in out["sweeps"] if s["workers"] == 1), None)
    for s in out["sweeps"]:
        s["scaling"] = base["wall_s"] / s["wall_s"] if base else None
    if base:
        out["overhead_per_run_s"] = (base["wall_s"] - out["bare_wall_s"]) / len(specs)
        out["outside_runs_per_run_s"] = base["wall_s"] / len(specs) - base["mean_run_wall_in_task_s"]
    out["load_after"] = os.getloadavg()[0]
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, default=3.0, help="simulated seconds per run (default 3)")
    parser.add_argument(
        "--speeds", type=_numbers, default=[0.2, 0.3, 0.4, 0.5], help="robot speeds in m/s (default 0.2,0.3,0.4,0.5)"
    )
    parser.add_argument(
        "--workers", type=lambda t: _numbers(t, int), default=[1, 2], help="worker counts (default 1,2)"
    )


def run(args: argparse.Namespace) -> None:
    f = measure_sweep(args.duration, args.speeds, args.workers)
    print(
        f"sweep grid: {f['runs']} runs of the sudden start, {f['duration_s']:g} simulated s each; "
        f"{f['cores']} cores; 1-min load average {f['load_before']:.2f} before, {f['load_after']:.2f} after"
    )
    bare = f["bare_wall_s"]
    print(f"bare run_scenario, one after the other: {bare:.1f} s ({60 * f['runs'] / bare:.1f} runs/min)")
    for s in f["sweeps"]:
        scaling = "" if s["scaling"] is None else f", {s['scaling']:.2f}× one worker"
        print(
            f"sweep on {s['workers']} worker(s): {s['wall_s']:.1f} s, {s['runs_per_min']:.1f} runs/min{scaling} "
            f"(cluster start {s['cluster_start_s']:.1f} s apart; a run's own wall "
            f"{s['mean_run_wall_in_task_s']:.2f} s; {s['failed']} failed)"
        )
    if "overhead_per_run_s" in f:
        print(
            f"engine overhead per run: (1-worker sweep − bare) / runs {1000 * f['overhead_per_run_s']:.0f} ms; "
            f"outside run_scenario on 1 worker {1000 * f['outside_runs_per_run_s']:.0f} ms"
        )
