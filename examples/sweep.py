"""A small sweep from Python: the sudden start in two modes at two speeds, on a local Dask cluster,
and the results table read back, one line per run.

    .venv/bin/python examples/sweep.py [--out runs/example-sweep] [--workers 2] [--duration 1.0]

Each run is one Dask task calling ``evservo.runs.run_scenario``, as ``evservo sweep GRID.toml`` does
(docs/sweeps.md); the table is ``OUT/results.parquet`` (and ``.csv``). Run it twice: the second time
every run comes from the cache.
"""

from __future__ import annotations

import argparse

from evservo.runs import Grid, read_table, run_sweep


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/example-sweep", help="the sweep's folder (records, table)")
    ap.add_argument("--workers", type=int, default=2, help="local worker processes")
    ap.add_argument("--duration", type=float, default=1.0, help="simulated seconds per run")
    args = ap.parse_args(argv)

    grid = Grid(
        "sudden-start",
        axes={"mode": ["events", "classical"], "speed_m_s": [0.3, 0.6]},  # 2 × 2 grid points
        seeds=(0,),
        duration_s=args.duration,
    )
    result = run_sweep(grid, args.out, workers=args.workers, progress=False, echo=lambda line: None)
    print(f"{result.total} runs: {result.finished} finished, {result.cached} cached, {result.failed} failed")
    rows = read_table(args.out)
    for row in rows:
        latency = "none" if row["response_latency_s"] is None else f"{1000 * row['response_latency_s']:.0f} ms"
        print(
            f"{row['mode']:9s} {row['speed_m_s']:.1f} m/s: lost={row['lost']!s:5} "
            f"max error {row['max_error_px']:5.1f} px, response {latency}"
        )
    return rows


if __name__ == "__main__":  # Dask starts its workers by importing this file again: the work stays under the guard
    main()
