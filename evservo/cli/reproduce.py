"""``evservo reproduce``: every experiment of the paper and the benchmarks, into one report.

    evservo reproduce [--out report/] [--quick] [--jobs N] [--only figs45,fig8,...] [--no-progress]
                      [--dashboard-address HOST:PORT]
                      [--stability-rule oscillation|reversals] [--map-seeds 0,1]

Writes OUT/index.md (figures and tables, each captioned with what it shows and the command),
OUT/results.json (every number of the tables), the PNGs and OUT/traces/; the closed-loop runs go to
the result store OUT/runs/ (a sweep folder, keyed by fingerprint), so that the same command again
reuses every finished run and runs only those a changed parameter changes. ``--quick`` runs short
versions (two to four minutes on 2 cores; what the tests run). Bad options print one line
``evservo reproduce: error: ...`` on stderr and return 2. Importing this module is cheap.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..reproduce.sections import SECTION_NAMES


def _sections(text: str) -> tuple[str, ...]:
    names = tuple(s.strip() for s in text.split(",") if s.strip())
    bad = [s for s in names if s not in SECTION_NAMES]
    if not names or bad:
        raise argparse.ArgumentTypeError(
            f"--only takes a comma-separated subset of {','.join(SECTION_NAMES)}, got {text!r}"
        )
    return names


def _seeds(text: str) -> tuple[int, ...]:
    try:
        seeds = tuple(int(s) for s in text.split(",") if s.strip())
    except ValueError:
        seeds = ()
    if not seeds or any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"--map-seeds takes distinct comma-separated integers >= 0, got {text!r}")
    return seeds


def add_reproduce_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``reproduce`` on an ``add_subparsers()`` object; returns its parser."""
    p = subparsers.add_parser(
        "reproduce",
        help="run the paper's experiments and the benchmarks; write a report",
        description=__doc__.split("\n")[0],
    )
    p.add_argument("--out", type=Path, default=Path("report"), help="output directory (default report/)")
    p.add_argument("--quick", action="store_true", help="short runs and few speeds (two to four minutes on 2 cores)")
    p.add_argument("--jobs", type=int, default=2, help="local Dask worker processes (default 2)")
    p.add_argument("--only", type=_sections, help=f"comma-separated sections: {','.join(SECTION_NAMES)}")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    from .sweep import add_dashboard_argument

    add_dashboard_argument(p)
    p.add_argument(
        "--stability-rule",
        default=None,
        metavar="RULE",
        help="how the gain sweeps call a run stable: 'oscillation' of the true image error (default) or the old "
        "count of camera velocity reversals (evservo/runs/gains.py)",
    )
    p.add_argument(
        "--map-seeds",
        type=_seeds,
        default=None,
        metavar="S,S",
        help="the seeds of section 5's sweeps and map (default: the report's, 0,1,2,3; fewer is quicker, and "
        "the runs of these seeds are reused by a later report with more)",
    )
    return p


def main_reproduce(args) -> int:
    """Run ``evservo reproduce`` from parsed ``args``; 0 on success, 2 (one line on stderr) on bad input."""
    try:
        if args.jobs < 1:
            raise ValueError(f"--jobs must be >= 1 (worker processes), got {args.jobs}")
        if args.out.exists() and not args.out.is_dir():
            raise ValueError(f"--out {args.out} exists and is not a directory; give a directory")
        from ..reproduce.orchestrate import reproduce
        from ..runs.engine import check_dashboard_address

        check_dashboard_address(args.dashboard_address)
        from ..runs.gains import check_rule

        if args.stability_rule is not None:
            check_rule(args.stability_rule)

        res = reproduce(
            args.out,
            quick=args.quick,
            jobs=args.jobs,
            only=args.only,
            progress=not args.no_progress,
            dashboard_address=args.dashboard_address,
            stability_rule=args.stability_rule,
            map_seeds=args.map_seeds,
        )
    except ValueError as exc:
        print(f"evservo reproduce: error: {exc}", file=sys.stderr)
        return 2
    meta = res["meta"]
    print(f"wrote {args.out / 'index.md'} and {args.out / 'results.json'} in {meta['wall_time_s']:.0f} s")
    r = meta["runs"]
    if r["runs"]:
        print(f"  {r['runs']} runs: {r['reused']} reused from {r['store']}, {r['ran']} run now")
    for t in res.get("targets", []):
        measured = "–" if t["measured"] is None else f"{t['measured']:.2f}"
        print(f"  {'met    ' if t['met'] else 'NOT met'}  {t['target']}: {measured} (required {t['required']:g})")
    return 0
