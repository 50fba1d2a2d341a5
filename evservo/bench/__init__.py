"""Every benchmark, in one place: ``evservo bench <name> [options]`` (or ``python -m evservo.bench``).

A small dispatcher: each benchmark registers a name, a one-line help and a module with
``add_arguments(parser)`` and ``run(args)`` (it prints its figures). ``all`` runs every registered
benchmark with its default options. Add a benchmark by appending a :class:`Benchmark` to
:data:`BENCHMARKS`; modules are imported lazily (so ``--help`` stays fast). Figures are printed,
never asserted.

Layers above the core plug their own measurements in with :func:`register_probe` (the browser app
registers the cost of its snapshot publishing, which only its code can measure): the core never
imports them.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

PROBES: dict[str, Callable[..., dict[str, Any]]] = {}
"""Measurements registered by layers above the core, by name (``"publishing"``: the app's)."""


def register_probe(name: str, fn: Callable[..., dict[str, Any]]) -> None:
    """Make ``fn`` the measurement called ``name`` (the newest registration wins)."""
    if not callable(fn):
        raise ValueError(f"register_probe({name!r}, …) needs a callable, got {type(fn).__name__}")
    PROBES[name] = fn


@dataclass(frozen=True)
class Benchmark:
    """One subcommand: ``module`` holds ``add_arguments(parser)`` and ``run(args)``."""

    name: str
    help: str
    module: str

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        importlib.import_module(self.module).add_arguments(parser)

    def run(self, args: argparse.Namespace) -> None:
        importlib.import_module(self.module).run(args)


BENCHMARKS: list[Benchmark] = [
    Benchmark(
        "pipeline",
        "whole event pipeline on synthetic 2 Meps and the real DVS128 recording, "
        "beside dv-processing's and tonic's noise filters",
        "evservo.bench.pipeline",
    ),
    Benchmark(
        "tracker",
        "the event-driven cluster tracker per event and per 1 ms packet at 2 Meps and on the real "
        "recording, beside the pipeline on the same events",
        "evservo.bench.tracker",
    ),
    Benchmark(
        "render",
        "ms per frame of the fast renderer and of pybullet's TinyRenderer, both hand cameras, in the "
        "closed loop's view",
        "evservo.bench.render",
    ),
    Benchmark(
        "live",
        "the live path over loopback: evservo stream --speed X into the live source and the pipeline, "
        "lag p50/p99 and events received",
        "evservo.bench.live",
    ),
    Benchmark("io", "read/write speed of AEDAT 2.0, AEDAT4 and .npz on the real DVS128 recording", "evservo.bench.io"),
    Benchmark(
        "loop",
        "closed-loop real-time factor headless and with the app's snapshot publishing, "
        "peak RSS of a 60 s simulated run",
        "evservo.bench.loop",
    ),
    Benchmark(
        "sweep",
        "the sweep engine on Dask: runs per minute on 1 and 2 local workers, the scaling ratio, "
        "its overhead per run against a bare run_scenario",
        "evservo.bench.sweep",
    ),
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="evservo bench", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(
        dest="benchmark", required=True, metavar="{all," + ",".join(b.name for b in BENCHMARKS) + "}"
    )
    sub.add_parser("all", help="run every benchmark with its defaults")
    for bench in BENCHMARKS:
        bench.add_arguments(sub.add_parser(bench.name, help=bench.help))
    return parser


def main(argv: list[str] | None = None, out: Callable[[str], None] = print) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    chosen = BENCHMARKS if args.benchmark == "all" else [b for b in BENCHMARKS if b.name == args.benchmark]
    for bench in chosen:
        if args.benchmark == "all":
            sub = argparse.ArgumentParser()
            bench.add_arguments(sub)
            bench_args = sub.parse_args([])
        else:
            bench_args = args
        out(f"== {bench.name} ==")
        bench.run(bench_args)
    return 0
