"""The ``evservo`` command line.

    evservo run SCENARIO_OR_TOML | --config FILE.toml [--mode auto|events|classical] [--speed M_PER_S] [--seed N]
                [--duration S] [--out DIR] [--lambda L] [--lambda-classical L] [--no-plots]
    evservo compare SCENARIO --speeds 0.1,0.2,... [--modes auto,classical] [--out DIR] [--jobs N | --scheduler A] ...
    evservo sweep GRID.toml [--out DIR] [--workers N | --scheduler tcp://HOST:PORT] ...  (evservo/cli/sweep.py)
    evservo sweep-plot DIR [--view lines|heatmap] [--x KEY --y KEY --color KEY]         (evservo/cli/sweep.py)
    evservo replay FILE [--config FILE.toml] [--tau1 US --tau2 US --eps US --r PX --filter KIND ...] [--out DIR]
                                                                         (evservo/cli/replay.py)
    evservo stream FILE --port N [--loop] [--speed X]                       (evservo/cli/live.py)
    evservo live --stream HOST:PORT | --camera [SERIAL] --duration S [--record FILE] [--out DIR] (evservo/cli/live.py)
    evservo reproduce [--out report/] [--quick] [--jobs N] [--only SECTIONS]  (evservo/cli/reproduce.py)
    evservo bench {all,pipeline,io,loop,...} [options]                    (evservo/bench)
    evservo warmup                                                       (evservo/runs/warmup.py)
    evservo app [--host H] [--port P] [--scenario NAME]  (added by evservo_app/cli.py, the installed entry point)
    evservo clip SCENARIO --out FILE.mp4 [--duration S] [--last S]  (added by evservo_app/cli.py: the panels as an MP4)

``run`` writes DIR/trace.npz, DIR/summary.json and PNG plots and prints the summary's headline.
``compare`` runs each mode at each speed as a sweep (the engine of ``evservo sweep``: Dask, cached
in DIR) and prints, saves (compare.json, compare.csv) and plots (compare.png) the table. The core
never imports viser or ``evservo_app``: the installed ``evservo``
command is ``evservo_app.cli:main``, which adds the ``app`` subcommand through ``extra_commands``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from ..axis import check_axis_confidence_min
from ..control.arm import LIMIT_SCALINGS
from ..control.rotation import ROTATION_RULES
from ..control.stages import EVENT_SOURCES, MODES
from ..world.renderers import RENDERERS
from .live import add_live_parsers, main_live, main_stream
from .replay import add_replay_parser, main_replay
from .reproduce import add_reproduce_parser, main_reproduce
from .safety import (
    EXIT_INTERRUPTED,
    EXIT_SAVED_ELSEWHERE,
    EXIT_SYSTEM,
    EXIT_TERMINATED,
    SavedElsewhere,
    Terminated,
    check_outputs,
    raise_if_stopped,
    save_or_fallback,
    stopped_by,
    system_fault,
    terminate_cleanly,
)
from .sweep import add_dashboard_argument, add_sweep_parsers, main_sweep, main_sweep_plot


def _speeds(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--speeds must be comma-separated numbers in m/s, got {text!r}") from None
    if not values or any(v <= 0 for v in values):
        raise argparse.ArgumentTypeError(f"--speeds must hold numbers > 0 (m/s), got {text!r}")
    return values


def _modes(text: str) -> list[str]:
    modes = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in modes if m not in MODES]
    if not modes or bad:
        raise argparse.ArgumentTypeError(f"--modes must be a comma-separated subset of {MODES}, got {text!r}")
    return modes


def _axis_confidence_min(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--axis-confidence-min must be a number in [0, 1], got {text!r}") from None
    try:
        return check_axis_confidence_min(value, "--axis-confidence-min")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _tracker_min_age_taus(text: str) -> float:
    import math

    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 0.0 <= value <= 100.0):
        raise argparse.ArgumentTypeError(
            f"--tracker-min-age-taus must be a number in [0, 100] (position time constants), got {text!r}"
        )
    return value


def _scenario_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, help="sensor noise seed (integer >= 0)")
    p.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    p.add_argument(
        "--lambda",
        dest="lam",
        type=float,
        help="IBVS gain λ (1/s) for every stage (at most 2 × each stage's update rate: 2000 /s on "
        "events at 1 kHz, 60 /s on frames at 30 fps; give --lambda-classical for the frame stage's own)",
    )
    p.add_argument("--lambda-classical", dest="lam_c", type=float, help="λ (1/s) of the classical stage only")
    p.add_argument(
        "--dvs-rate",
        dest="dvs_rate",
        type=float,
        metavar="HZ",
        help="DVS packet rate = control rate of the event stages (Hz, default 1000)",
    )
    p.add_argument(
        "--frame-rate",
        dest="frame_rate",
        type=float,
        metavar="HZ",
        help="the frame camera's frame rate (Hz, default 30)",
    )
    p.add_argument(
        "--frame-delay-ms",
        dest="frame_delay_ms",
        type=float,
        metavar="MS",
        help="the frame camera's delay from exposure midpoint to usable features (ms, default 20.5)",
    )
    p.add_argument(
        "--feedforward",
        action="store_true",
        default=None,
        help="add the target's image velocity, measured by each source itself, to both servos",
    )
    _estimator_options(p)
    p.add_argument("--renderer", choices=RENDERERS, help="what draws the cameras' images")
    p.add_argument(
        "--source", choices=EVENT_SOURCES, help="stage 2's features: the paper's AVF or the event tracker (default avf)"
    )
    p.add_argument(
        "--rotation-rule",
        dest="rotation_rule",
        choices=ROTATION_RULES,
        help="when IBVS commands ωz, for every source: gated (default: only while the features' axis "
        "confidence >= --axis-confidence-min), always (the paper's (vx, vy, ωz), the old rule), never",
    )
    p.add_argument(
        "--axis-confidence-min",
        dest="axis_confidence_min",
        type=_axis_confidence_min,
        metavar="C",
        help="the gate's threshold on the axis confidence 1 − λmin/λmax, in [0, 1] (default 0.5, an "
        "assumption: evservo/axis.py)",
    )
    p.add_argument(
        "--tracker-min-age-taus",
        dest="tracker_min_age_taus",
        type=_tracker_min_age_taus,
        metavar="N",
        help="the age a supported event-tracker cluster needs before it becomes the tracked one (stage 2's "
        "features), in position time constants, in [0, 100] (default 1: 25 ms; 0: from the event that makes it "
        "supported, the old rule; evservo/pipeline/tracker_config.py)",
    )
    p.add_argument(
        "--limit-scaling",
        dest="limit_scaling",
        choices=LIMIT_SCALINGS,
        help="how q̇ meets the joint speed limits: separate (default: translation first, rotation in the "
        "headroom left) or together (one factor for the whole q̇, the old rule)",
    )
    p.add_argument("--out", type=Path, help="output directory")


def _positive(flag: str, unit: str, allow_zero: bool = False):
    """An argparse type: a finite number > 0 (>= 0 with ``allow_zero``), the error naming ``flag``."""
    import math

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and (value >= 0 if allow_zero else value > 0)):
            bound = ">= 0" if allow_zero else "> 0"
            raise argparse.ArgumentTypeError(f"{flag} must be a finite number {bound} ({unit}), got {text!r}")
        return value

    return parse


def _estimator_options(p: argparse.ArgumentParser) -> None:
    """``--estimator`` and its noise (evservo/control/estimator.py; defaults in evservo/loop/settings.py)."""
    from ..control.estimator import ESTIMATORS

    p.add_argument(
        "--estimator",
        choices=ESTIMATORS,
        help="kalman: a constant-velocity Kalman filter on each source's features gives the feed-forward's "
        "velocity and bridges packets or frames without features (default none)",
    )
    flags = (
        ("--estimator-sigma-px", "estimator_sigma_px", "px", False, "the event features' centre σ (DVS px; default 5)"),
        (
            "--estimator-sigma-classical-px",
            "estimator_sigma_classical_px",
            "px",
            False,
            "the frame camera's features' centre σ (its px; default 0.15)",
        ),
        (
            "--estimator-accel-psd",
            "estimator_accel_psd",
            "m²/s³",
            False,
            "the target's white-acceleration spectral density, both sensors (m²/s³; default 0.05)",
        ),
        (
            "--estimator-bridge-s",
            "estimator_bridge_s",
            "s",
            True,
            "the longest prediction standing in for missing features, both sensors (s; default 0.1)",
        ),
    )
    for flag, dest, unit, zero, text in flags:
        p.add_argument(flag, dest=dest, type=_positive(flag, unit, zero), metavar=unit.upper(), help=text)


def _stability_options(p: argparse.ArgumentParser) -> None:
    """``--stability-<field>`` for each threshold of the oscillation rule (evservo/runs/stability.py)."""
    from dataclasses import fields

    from ..runs.stability import StabilityConfig

    for f in fields(StabilityConfig):
        p.add_argument(
            f"--stability-{f.name.replace('_', '-')}",
            dest=f"stability_{f.name}",
            type=float,
            help=f"oscillation rule: {f.name} (default {f.default:g}; evservo/runs/stability.py)",
        )


def _stability(args):
    """The StabilityConfig of ``--stability-*`` (None when none is given: the defaults)."""
    from dataclasses import fields

    from ..runs.stability import StabilityConfig

    given = {f.name: getattr(args, f"stability_{f.name}", None) for f in fields(StabilityConfig)}
    given = {k: v for k, v in given.items() if v is not None}
    return StabilityConfig(**given) if given else None


def build_parser(extra_commands=()) -> argparse.ArgumentParser:
    """The parser of the core's commands, plus ``(name, add_parser(subparsers), handler)`` extras."""
    parser = argparse.ArgumentParser(
        prog="evservo", description="Event-based visual servoing, headless and in the browser."
    )
    from ..runs.fingerprint import package_version

    parser.add_argument("--version", action="version", version=f"evservo {package_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scenario headless: trace, summary, plots")
    run.add_argument(
        "scenario",
        nargs="?",
        help="a built-in name (sudden-start, line, circle, stop-and-go, two-robots, arm-still) or a .toml file",
    )
    run.add_argument(
        "--config",
        type=Path,
        metavar="FILE.toml",
        help="a scenario file (as the positional one; e.g. the app's 'Export settings'); flags override it",
    )
    run.add_argument("--mode", choices=MODES)
    run.add_argument("--speed", type=float, help="top speed of the tracked robot (m/s); other robots scale alike")
    run.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    run.add_argument(
        "--record",
        type=Path,
        metavar="EVENTS_FILE",
        help="also write the simulated DVS stream (.aedat4 opens in iniVation's DV, or .npz)",
    )
    _scenario_options(run)
    _stability_options(run)
    cmp_ = sub.add_parser("compare", help="auto against classical (or --modes) over --speeds")
    cmp_.add_argument("scenario")
    cmp_.add_argument("--speeds", type=_speeds, required=True, help="comma-separated speeds in m/s")
    cmp_.add_argument(
        "--modes", type=_modes, default=["auto", "classical"], help="comma-separated modes (default auto,classical)"
    )
    cmp_.add_argument("--jobs", type=int, default=1, help="local worker processes (default 1)")
    cmp_.add_argument("--scheduler", help="run on a running Dask scheduler instead (tcp://HOST:PORT)")
    cmp_.add_argument("--force", action="store_true", help="run again the runs already finished in --out")
    add_dashboard_argument(cmp_)
    _scenario_options(cmp_)
    add_sweep_parsers(sub)  # cheap: Dask is imported only when a sweep runs
    add_replay_parser(sub)  # cheap: the pipeline is imported only when replay runs
    add_live_parsers(sub)  # cheap: dv-processing is imported only by the commands' children
    add_reproduce_parser(sub)  # cheap: the experiments are imported only when it runs
    sub.add_parser(
        "warmup",
        help="compile every numba kernel of the loop now (or load it from the cache), so that no run waits",
    )
    bench = sub.add_parser(
        "bench", help="benchmarks: pipeline, event files, closed loop (figures, never asserted)", add_help=False
    )
    bench.add_argument("bench_args", nargs=argparse.REMAINDER, help="`evservo bench --help` lists them")
    for _name, add_parser, _handler in extra_commands:
        add_parser(sub)
    return parser


def scenario_source(args) -> str | Path:
    """The scenario ``evservo run`` names: the positional name or file, or ``--config FILE.toml`` (one of them)."""
    config = getattr(args, "config", None)
    if config is not None and args.scenario is not None:
        raise ValueError(
            f"give the scenario once: either {args.scenario!r} or --config {config}, not both "
            "(--config is the scenario file; override its values with the flags)"
        )
    if config is not None:
        if config.suffix != ".toml":
            raise ValueError(f"--config must be a scenario file ending in .toml, got {config}")
        return config
    if args.scenario is None:
        raise ValueError("give a scenario: a built-in name, a .toml file, or --config FILE.toml")
    return args.scenario


def _scenario(args, mode=None, speed=None):
    from ..loop import load_scenario

    lam = args.lam
    lam_c = args.lam_c if args.lam_c is not None else args.lam
    return load_scenario(scenario_source(args)).with_overrides(
        mode=mode,
        speed_m_s=speed,
        seed=args.seed,
        duration_s=args.duration,
        lambda_per_s=lam,
        lambda_classical_per_s=lam_c,
        feedforward=args.feedforward,
        dvs_rate_hz=args.dvs_rate,
        frame_rate_hz=args.frame_rate,
        frame_delay_s=None if args.frame_delay_ms is None else args.frame_delay_ms / 1000.0,
        renderer=args.renderer,
        source=args.source,
        rotation_rule=args.rotation_rule,
        axis_confidence_min=args.axis_confidence_min,
        limit_scaling=args.limit_scaling,
        estimator=args.estimator,
        estimator_sigma_px=args.estimator_sigma_px,
        estimator_sigma_classical_px=args.estimator_sigma_classical_px,
        estimator_accel_psd_m2_s3=args.estimator_accel_psd,
        estimator_max_bridge_s=args.estimator_bridge_s,
        tracked_min_age_taus=args.tracker_min_age_taus,
    )


def _inside(path: Path, directory: Path) -> bool:
    """Whether the file ``path`` lies directly in ``directory`` (links resolved)."""
    return os.path.realpath(path.parent) == os.path.realpath(directory)


def cmd_run(args) -> int:
    from tqdm import tqdm

    from ..io.atomic import earlier_outputs
    from ..runs.run import RUN_OUTPUTS, expected_output_bytes, run_scenario, write_outputs

    sc = _scenario(args, args.mode, args.speed)
    stability = _stability(args)
    if stability is not None:  # windows longer than the run: said before the run, not after
        onset = sc.target.motion_onset_s
        stability.check_run(sc.duration_s, None if onset is None else onset / sc.settings.robot_speed_scale)
    out = args.out or Path("runs") / f"{sc.name}-{sc.settings.mode}"
    record_in_set = args.record is not None and _inside(args.record, out)  # then part of the set it replaces
    names = RUN_OUTPUTS | ({args.record.name} if record_in_set else set())
    need = expected_output_bytes(sc.duration_s, 1.0 / sc.dvs_rate_hz, not args.no_plots, args.record is not None)
    check_outputs(out, args.record, need, earlier_outputs(names))  # say it before a long run, not after
    bar = tqdm(
        total=round(sc.duration_s, 3),
        unit="sim s",
        bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} sim s [{elapsed}<{remaining}]",
    )

    def progress(t, total):
        raise_if_stopped()  # a SIGTERM or Ctrl-C whose exception a kernel's call lost stops the run here
        bar.update(min(t, total) - bar.n)  # tqdm redraws at most every mininterval

    result = run_scenario(
        sc, progress=progress, speed_m_s=args.speed, record=args.record is not None, stability=stability
    )
    bar.close()
    s = result.summary
    lat = "none" if s["response_latency_s"] is None else f"{1000 * s['response_latency_s']:.0f} ms"
    print(
        f"{sc.name} [{s['mode']}] lost={s['lost']} rms={s['rms_error_px']:.1f} px max={s['max_error_px']:.1f} px "
        f"latency={lat} oscillating={s['oscillating']} switches={[round(t, 3) for t in s['stage_switch_times_s']]} "
        f"sim={s['sim_time_s']:.2f} s wall={s['wall_time_s']:.2f} s rtf={s['rtf']:.2f}"
    )

    def write(dest: Path) -> list[Path]:
        from ..events import DVS128
        from ..io.open import write_events

        def record(stage: Path) -> list[Path]:
            return [write_events(stage / args.record.name, result.events, DVS128)]

        elsewhere = dest != out  # the fallback folder takes the recording too
        in_set = args.record is not None and (record_in_set or elsewhere)
        written = write_outputs(result, dest, plots=not args.no_plots, extra=record if in_set else None)
        if args.record is not None and not in_set:
            written.append(write_events(args.record, result.events, DVS128))
        return written

    written = save_or_fallback(write, out)
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def cmd_compare(args) -> int:
    from ..runs.compare import compare_grid, compare_row, format_table, write_compare
    from ..runs.engine import check_dashboard_address
    from ..runs.store import SweepStore, sweep_lock
    from ..runs.sweep import run_sweep

    if args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1 (local worker processes), got {args.jobs}")
    grid = compare_grid(_scenario(args), args.speeds, args.modes)  # every other option as `evservo run` takes it
    out = args.out or Path("runs") / f"compare-{Path(args.scenario).stem}"
    check_outputs(out)  # before the runs, not after
    workers = None if args.scheduler else args.jobs
    check_dashboard_address(args.dashboard_address)
    where = {"workers": workers, "scheduler": args.scheduler, "dashboard_address": args.dashboard_address}
    with sweep_lock(out):  # a second compare or sweep on this folder would compute every run twice
        result = run_sweep(grid, out, **where, force=args.force)
    store = SweepStore(out)
    rows = [compare_row(store.record(r["key"])["summary"]) for r in result.rows if r["status"] == "ok"]
    print(format_table(rows))
    written = write_compare(rows, out)
    print("wrote " + ", ".join(str(p) for p in written))
    return 1 if result.failed else 0


def cmd_warmup(args) -> int:
    from ..runs.warmup import WARMUP_DURATION_S, warm_up

    t0 = time.perf_counter()
    runs = warm_up()
    for r in runs:
        print(f"  {r.mode}/{r.source}: {WARMUP_DURATION_S:g} s simulated, stages {r.stages}, {r.wall_s:.1f} s")
    print(f"evservo warmup: every numba kernel of the loop compiled or loaded in {time.perf_counter() - t0:.1f} s")
    return 0 if all(2 in r.stages for r in runs) else 1


def cmd_bench(args) -> int:
    from ..bench import main as bench_main

    return bench_main(args.bench_args)


def main(argv: list[str] | None = None, extra_commands=()) -> int:
    """Run one command; ``extra_commands`` as in :func:`build_parser` (the app adds ``app``).

    Bad input is one line on stderr and exit code 2; Ctrl-C (130) and SIGTERM (143) end the command
    cleanly, leaving no temporary file (:mod:`evservo.cli.safety`)."""
    parser = build_parser(extra_commands)
    args = parser.parse_args(argv)
    handlers = {
        "run": cmd_run,
        "compare": cmd_compare,
        "replay": main_replay,
        "live": main_live,
        "stream": main_stream,
        "reproduce": main_reproduce,
        "bench": cmd_bench,
        "warmup": cmd_warmup,
        "sweep": main_sweep,
        "sweep-plot": main_sweep_plot,
    }
    handlers.update({name: handler for name, _add, handler in extra_commands})
    try:
        with terminate_cleanly():
            try:
                return handlers[args.command](args)
            except Exception as exc:
                stop = stopped_by(exc)  # e.g. numba's SystemError wrapping the handler's exception
                if stop is None:
                    raise
                raise type(stop)(str(stop)) from exc
    except ValueError as exc:
        print(f"evservo {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except SavedElsewhere as exc:
        print(f"evservo {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_SAVED_ELSEWHERE
    except OSError as exc:
        print(system_fault(args.command, exc), file=sys.stderr)
        return EXIT_SYSTEM
    except (KeyboardInterrupt, Terminated) as exc:
        why = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted (Ctrl-C)"
        print(f"evservo {args.command}: {why}; no output was left half-written", file=sys.stderr)
        return EXIT_TERMINATED if isinstance(exc, Terminated) else EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
