"""The installed ``evservo`` command: the core's commands (evservo.cli) plus ``evservo app`` and ``evservo clip``.

It lives in the app so that the headless core never imports the GUI layer; the core's commands
run exactly as ``python -m evservo.cli`` would, and viser is imported only when ``evservo app``
runs. It also registers the app's publishing probe with the core's benchmarks
(:func:`evservo.bench.register_probe`), measured by ``evservo bench loop`` and ``evservo reproduce``.
"""

from __future__ import annotations

import argparse
import sys

from evservo import cli as core_cli
from evservo.bench import register_probe


def add_app_parser(sub) -> None:
    """``evservo app [--host 127.0.0.1] [--port 8080] [--scenario NAME_OR_TOML] [--data-dir DIR|auto|off]``."""
    app = sub.add_parser("app", help="the browser app (viser): live 3D view, panels and sliders")
    app.add_argument(
        "--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1; 0.0.0.0 in a container)"
    )
    app.add_argument(
        "--port", type=int, default=8080, help="TCP port (default 8080; in use: an error; 0: any free port, printed)"
    )
    app.add_argument("--scenario", default=None, help="a built-in scenario name or a .toml file")
    app.add_argument(
        "--data-dir",
        default="auto",
        metavar="DIR",
        help="the only folder 'File on the server' may replay from (default auto: ../shared/data/dvs128 "
        "beside the checkout when present; off: none)",
    )


def cmd_app(args: argparse.Namespace) -> int:
    from .launch import serve  # only this command pulls in viser

    return serve(host=args.host, port=args.port, scenario=args.scenario, data_dir=args.data_dir)


def add_clip_parser(sub) -> None:
    """``evservo clip SCENARIO --out FILE.mp4 [--duration S] [--last S] [--sim-ms-per-frame MS] [--fps HZ]``."""
    clip = sub.add_parser("clip", help="a headless run as an MP4 of the panels, the time and the markers")
    clip.add_argument("scenario", help="a built-in scenario name or a .toml file")
    clip.add_argument("--out", required=True, metavar="FILE.mp4", help="the clip to write (atomically)")
    clip.add_argument("--duration", type=float, default=1.0, help="simulated seconds to run (default 1.0 s)")
    clip.add_argument(
        "--last", type=float, default=None, help="only the last this many sim seconds (default: all kept, ≤ 10 s)"
    )
    clip.add_argument(
        "--sim-ms-per-frame", type=float, default=10.0, help="sim time between two frames (ms; default 10)"
    )
    clip.add_argument("--fps", type=float, default=30.0, help="frames per second of video (Hz; default 30)")


def cmd_clip(args: argparse.Namespace) -> int:
    from evservo.io.video import Playback

    from .clip_run import record_clip  # the app's drawing and loop, never viser

    playback = Playback(args.fps, args.sim_ms_per_frame)
    n = record_clip(args.scenario, args.duration, args.out, playback, args.last)
    print(f"wrote {args.out}: {n} frames, {playback.describe()}")
    return 0


def _publishing_probe(scenario: str, duration_s: float) -> dict:
    from .publish_probe import measure  # imports the app's images and the loop: only when the benchmark runs

    return measure(scenario, duration_s)


EXTRA_COMMANDS = (("app", add_app_parser, cmd_app), ("clip", add_clip_parser, cmd_clip))
"""The commands the app adds to the core's (name, add_parser(subparsers), handler)."""


def main(argv: list[str] | None = None) -> int:
    register_probe("publishing", _publishing_probe)
    return core_cli.main(argv, extra_commands=list(EXTRA_COMMANDS))


if __name__ == "__main__":
    sys.exit(main())
