"""``evservo sweep`` and ``evservo sweep-plot``: a grid of runs on Dask, and plots of its table.

    evservo sweep GRID.toml [--out DIR] [--workers N | --scheduler tcp://HOST:PORT] [--traces] [--force]
                  [--connect-timeout S] [--dashboard-address HOST:PORT] [--no-progress]
    evservo sweep-plot DIR [--view lines|heatmap] [--x KEY] [--y KEY] [--color KEY] [--value FIGURE] [--out PNG]

``sweep`` runs every run of the grid not finished before in DIR (default ``runs/sweep-<grid name>``)
and writes DIR/results.parquet and DIR/results.csv (docs/sweeps.md). It returns 0 when every run
finished, 1 when some raised (their rows hold the error), 2 on bad input (one line on stderr, before
any run starts), 4 on a fault of the file system (one line: no space, read-only, a folder gone) and 130
when interrupted (finished runs are kept; the same command resumes).
``sweep-plot`` without ``--view``/``--x`` writes the built-in views to DIR/plots/. Importing this
module is cheap: Dask and the loop load only when a command runs.
"""

from __future__ import annotations

import sys
from pathlib import Path


def add_dashboard_argument(p) -> None:
    p.add_argument(
        "--dashboard-address",
        default="127.0.0.1:0",
        metavar="HOST:PORT",
        help="where the local cluster's Dask dashboard listens (default 127.0.0.1:0: loopback, a free port; "
        "0.0.0.0:PORT shows it to every machine that can reach this one)",
    )


def add_sweep_parsers(subparsers) -> None:
    """Register ``sweep`` and ``sweep-plot`` on an ``add_subparsers()`` object."""
    p = subparsers.add_parser("sweep", help="a grid of runs on Dask (laptop or cluster): one table of results")
    p.add_argument("grid", type=Path, help="the grid file (TOML; docs/sweeps.md)")
    p.add_argument("--out", type=Path, help="output directory (default runs/sweep-<grid name>)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    where.add_argument(
        "--scheduler", help="a running Dask scheduler: tcp://HOST:PORT or its scheduler JSON file (docs/sweeps.md)"
    )
    p.add_argument("--traces", action="store_true", help="also keep each run's trace as DIR/traces/<key>.npz")
    p.add_argument("--force", action="store_true", help="run every run again, even those finished before")
    p.add_argument("--connect-timeout", type=float, default=10.0, help="seconds to wait for --scheduler (default 10)")
    add_dashboard_argument(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    q = subparsers.add_parser("sweep-plot", help="plots of a sweep's table (PNG)")
    q.add_argument("dir", type=Path, help="the sweep's output directory")
    q.add_argument("--view", choices=("lines", "heatmap"), help="one view (default: the built-in set)")
    q.add_argument("--x", help="the key on the x axis")
    q.add_argument("--y", help="lines: the figure on the y axis; heatmap: the key on the y axis")
    q.add_argument("--color", help="lines: one line per value of this key (e.g. mode)")
    q.add_argument("--value", help="heatmap: the figure in the cells (default max_error_px)")
    q.add_argument("--out", type=Path, help="the PNG (one view) or the folder (built-in views)")


def main_sweep(args) -> int:
    """Run ``evservo sweep`` from parsed ``args``."""
    from ..io.atomic import check_writable_dir
    from ..runs.engine import check_dashboard_address, check_timeout, scheduler_address
    from ..runs.grid import load_grid
    from ..runs.store import sweep_lock
    from ..runs.sweep import run_sweep
    from .safety import EXIT_SYSTEM, stop_handled, system_fault

    out = args.out or Path("runs") / f"sweep-{args.grid.stem}"
    try:
        if args.workers is not None and args.workers < 1:
            raise ValueError(f"--workers must be >= 1 (worker processes on this machine), got {args.workers}")
        check_timeout(args.connect_timeout)
        check_dashboard_address(args.dashboard_address)
        if args.scheduler is not None:
            scheduler_address(args.scheduler)  # a bad address or scheduler file: before the folder is touched
        check_writable_dir(out, "--out")  # a dangling or looping link, a file, read-only: before any run
        grid = load_grid(args.grid)
        with sweep_lock(out):
            result = run_sweep(
                grid,
                out,
                workers=args.workers,
                scheduler=args.scheduler,
                traces=args.traces,
                force=args.force,
                progress=not args.no_progress,
                connect_timeout_s=args.connect_timeout,
                dashboard_address=args.dashboard_address,
            )
    except ValueError as exc:
        print(f"evservo sweep: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(system_fault("sweep", exc) + f"; finished runs are kept in {out}/records", file=sys.stderr)
        return EXIT_SYSTEM
    except KeyboardInterrupt:
        stop_handled()
        print(
            f"evservo sweep: interrupted; finished runs are kept in {out}; run the same command to resume",
            file=sys.stderr,
        )
        return 130
    return 1 if result.failed else 0


def main_sweep_plot(args) -> int:
    """Run ``evservo sweep-plot`` from parsed ``args``."""
    from ..runs.sweep_plots import plot_sweep

    try:
        written = plot_sweep(args.dir, args.view, args.x, args.y, args.color, args.value, args.out)
    except ValueError as exc:
        print(f"evservo sweep-plot: error: {exc}", file=sys.stderr)
        return 2
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
