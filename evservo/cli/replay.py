"""``evservo replay``: run the pipeline over an event file and write a summary and PNGs.

    evservo replay FILE [--config FILE.toml] [--tau1 US] [--tau2 US] [--eps US] [--r PX]
                        [--filter background_activity|median|none] [--correlation-us US]
                        [--source avf|tracker] [--packet-us US] [--window-us US] [--images N] [--out DIR]
                        [--no-plots] [--no-progress]

Unset pipeline options keep :class:`~evservo.pipeline.PipelineConfig`'s defaults (made for the
simulated robot: τ1 = 50 ms, τ2 = 1 s), or, with ``--config FILE.toml`` (a scenario file, e.g. the app's
export), that file's pipeline and tracker parameters and stage-2 source; the flags override either.
A hand-moved pen in the real DVS128 recording wants about ``--tau1 5000 --tau2 60000`` (see
tests/runs/test_replay.py). Writes DIR/summary.json and
event_windows.png, dt_histogram.png, cluster_tracks.png (and, with ``--source tracker``, the event
tracker's track in tracker_track.png and per window in the summary); prints a one-line headline.
Bad input (missing or malformed file, τ1 >= τ2, a non-positive ε or r, ...) prints one line
``evservo replay: error: ...`` on stderr and returns 2. Importing this module is cheap.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from ..control.stages import EVENT_SOURCES

FILTER_CHOICES = ("background_activity", "median", "none")
SOURCE_CHOICES = EVENT_SOURCES
"""The event feature sources (:data:`evservo.control.stages.EVENT_SOURCES`)."""
DESCRIPTION = (
    "Run the event pipeline over a recording at full speed, in packets of --packet-us, and write "
    "DIR/summary.json (events read and kept, transitions per class, clusters and AVF per window) and "
    "event_windows.png, dt_histogram.png, cluster_tracks.png. Unset options keep the pipeline's defaults "
    "(made for the simulated robot: tau1 = 50 ms, tau2 = 1 s); a hand-moved pen in the real DVS128 "
    "recording wants about --tau1 5000 --tau2 60000."
)


def add_replay_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``replay`` subcommand on an ``add_subparsers()`` object; returns its parser."""
    p = subparsers.add_parser(
        "replay", help="replay an event file (AEDAT 2.0, AEDAT4, .npz) through the pipeline", description=DESCRIPTION
    )
    p.add_argument("file", type=Path, help="event file; the format is recognised by content")
    add_pipeline_flags(p)
    p.add_argument("--out", type=Path, metavar="DIR", help="output directory (default runs/replay-<file stem>)")
    p.add_argument("--no-plots", action="store_true", help="write only summary.json")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=main_replay)
    return p


def add_pipeline_flags(p: argparse.ArgumentParser) -> None:
    """The pipeline's and the replay cut's flags (``--config``, ``--tau1`` ... ``--images``), shared with
    ``evservo live``."""
    p.add_argument(
        "--config",
        type=Path,
        metavar="FILE.toml",
        help="a scenario file (docs/scenarios.md; the app's 'Export settings'): its pipeline and tracker parameters "
        "and its stage-2 source; the flags below override them",
    )
    p.add_argument("--tau1", type=int, metavar="US", help="lower edge τ1 of the band of interest (µs)")
    p.add_argument("--tau2", type=int, metavar="US", help="upper edge τ2 of the band of interest (µs)")
    p.add_argument("--eps", type=int, metavar="US", help="cluster time tolerance ε (µs)")
    p.add_argument("--r", type=float, metavar="PX", help="cluster radius r (px)")
    p.add_argument("--filter", metavar="KIND", help=f"noise filter: {'|'.join(FILTER_CHOICES)}")
    p.add_argument(
        "--correlation-us", type=int, metavar="US", help="correlation time of the background-activity filter (µs)"
    )
    p.add_argument(
        "--source",
        metavar="SOURCE",
        help="feature source: avf (the paper's, always run; the default) or tracker (the event tracker too, its "
        "track in tracker_track.png)",
    )
    p.add_argument("--packet-us", type=int, default=1000, metavar="US", help="packet length (µs, default 1000)")
    p.add_argument(
        "--window-us",
        type=int,
        default=100_000,
        metavar="US",
        help="statistics window (µs, a multiple of --packet-us, default 100000)",
    )
    p.add_argument(
        "--images", type=int, default=6, metavar="N", help="windows shown in event_windows.png (0..24, default 6)"
    )


def _check_flags(args) -> None:
    """Flag-level checks, so the message names the flag; the config classes check again."""

    def need(ok: bool, message: str) -> None:
        if not ok:
            raise ValueError(message)

    for flag, value, what in (
        ("--tau1", args.tau1, "µs, the band's lower edge τ1"),
        ("--tau2", args.tau2, "µs, the band's upper edge τ2"),
        ("--eps", args.eps, "µs, the cluster time tolerance ε"),
        ("--r", args.r, "px, the cluster radius r"),
        ("--correlation-us", args.correlation_us, "µs, the filter's correlation time"),
        ("--packet-us", args.packet_us, "µs per packet"),
        ("--window-us", args.window_us, "µs per statistics window"),
    ):
        need(value is None or value > 0, f"{flag} must be > 0 ({what}), got {value}")
    need(
        args.filter is None or args.filter in FILTER_CHOICES,
        f"--filter must be one of {', '.join(FILTER_CHOICES)}, got {args.filter!r}",
    )
    need(
        args.source is None or args.source in SOURCE_CHOICES,
        f"--source must be one of {', '.join(SOURCE_CHOICES)}, got {args.source!r}",
    )
    need(0 <= args.images <= 24, f"--images must be in 0..24, got {args.images}")


def config_pipeline(path: Path | None):
    """(PipelineConfig, stage-2 source) of the scenario file ``path`` (``--config``), or the defaults for None."""
    from ..pipeline import PipelineConfig

    if path is None:
        return PipelineConfig(), "avf"
    if Path(path).suffix != ".toml":
        raise ValueError(f"--config must be a scenario file ending in .toml (docs/scenarios.md), got {path}")
    from ..loop.scenario_toml import load_toml

    settings = load_toml(path).settings
    return settings.pipeline, settings.source


def pipeline_config_from_args(args):
    """The :class:`~evservo.pipeline.PipelineConfig` the flags ask for: unset flags keep ``--config``'s values,
    else the defaults. The tracker runs when the source (``--source``, else the file's) is ``tracker``, with the
    file's tracker parameters when it has them."""
    from ..pipeline import TrackerConfig

    _check_flags(args)
    cfg, file_source = config_pipeline(getattr(args, "config", None))
    source = args.source if args.source is not None else file_source
    tau1 = cfg.classify.tau1_us if args.tau1 is None else args.tau1
    tau2 = cfg.classify.tau2_us if args.tau2 is None else args.tau2
    if not tau1 < tau2:
        raise ValueError(f"--tau1 must be < --tau2 (the band is τ1 <= Δt <= τ2), got τ1 = {tau1} µs, τ2 = {tau2} µs")
    flt = cfg.filter
    if args.filter is not None:
        flt = replace(flt, kind=args.filter)
    if args.correlation_us is not None:
        flt = replace(flt, correlation_time_us=args.correlation_us)
    cl = cfg.cluster
    if args.eps is not None:
        cl = replace(cl, eps_us=args.eps)
    if args.r is not None:
        cl = replace(cl, r_px=args.r)
    tracker = (cfg.tracker or TrackerConfig()) if source == "tracker" else None
    return replace(
        cfg, filter=flt, classify=replace(cfg.classify, tau1_us=tau1, tau2_us=tau2), cluster=cl, tracker=tracker
    )


def _stop_checked(source):
    """``source`` (a :class:`~evservo.runs.replay.ChunkSource`) with a check before each chunk: a Ctrl-C or
    SIGTERM whose exception a kernel's call lost ends the replay there (:func:`.safety.raise_if_stopped`)."""
    from dataclasses import replace

    from .safety import raise_if_stopped

    def chunks():
        for events in source.chunks():
            raise_if_stopped()
            yield events

    return replace(source, chunks=chunks)


def _run(args) -> int:
    from ..io.atomic import check_writable_dir, earlier_outputs
    from ..runs.replay import (
        REPLAY_OUTPUT_BYTES,
        REPLAY_OUTPUTS,
        ReplayConfig,
        _open,
        replay_source,
        summary_dict,
        write_replay,
    )
    from .safety import save_or_fallback

    cfg = pipeline_config_from_args(args)
    rc = ReplayConfig(packet_us=args.packet_us, window_us=args.window_us, image_windows=args.images)
    if not args.file.is_file():
        raise ValueError(
            f"event file {args.file} does not exist" if not args.file.exists() else f"{args.file} is not a file"
        )
    out = args.out or Path("runs") / f"replay-{args.file.stem}"
    need = REPLAY_OUTPUT_BYTES if not args.no_plots else 100_000
    check_writable_dir(out, "--out", need, earlier_outputs(REPLAY_OUTPUTS))  # before the replay, not after
    result = replay_source(_stop_checked(_open(args.file)), cfg, rc, progress=not args.no_progress)
    written = save_or_fallback(lambda dest: write_replay(result, dest, plots=not args.no_plots), out)
    s = summary_dict(result)
    t = s["transitions"]
    print(
        f"{args.file.name}: {s['events_read']:,} events read, {s['events_kept']:,} kept "
        f"({100 * s['kept_fraction']:.1f} %), "
        f"transitions fast/band/slow {t['fast']:,}/{t['band']:,}/{t['slow']:,}, band clusters in "
        f"{s['windows_with_band_clusters']}/{s['n_windows']} windows, AVF in {s['windows_with_avf']}"
        + (f", tracked in {s['windows_with_track']}" if s["tracker_run"] else "")
        + f"; {s['run']['events_per_s'] or 0:,} ev/s"
    )
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def main_replay(args) -> int:
    """Run ``evservo replay`` from parsed ``args``; 0 on success, 2 (one line on stderr) on bad input."""
    from .safety import EXIT_SAVED_ELSEWHERE, EXIT_SYSTEM, SavedElsewhere, system_fault

    try:
        return _run(args)
    except SavedElsewhere as exc:
        print(f"evservo replay: error: {exc}", file=sys.stderr)
        return EXIT_SAVED_ELSEWHERE
    except OSError as exc:
        print(system_fault("replay", exc), file=sys.stderr)
        return EXIT_SYSTEM
    except ValueError as exc:
        print(f"evservo replay: error: {exc}".replace("\n", " "), file=sys.stderr)
        return 2


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry: ``python -m evservo.cli.replay FILE ...``."""
    parser = argparse.ArgumentParser(prog="evservo")
    add_replay_parser(parser.add_subparsers(dest="command", required=True))
    return main_replay(parser.parse_args(["replay", *(sys.argv[1:] if argv is None else argv)]))


if __name__ == "__main__":
    sys.exit(main())
