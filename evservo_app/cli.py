"""The installed ``evservo`` command: the core's commands (evservo.cli) plus ``evservo app``.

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
    """``evservo app [--host 127.0.0.1] [--port 8080] [--scenario NAME_OR_TOML]``."""
    app = sub.add_parser("app", help="the browser app (viser): live 3D view, panels and sliders")
    app.add_argument(
        "--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1; 0.0.0.0 in a container)"
    )
    app.add_argument("--port", type=int, default=8080, help="TCP port (default 8080)")
    app.add_argument("--scenario", default=None, help="a built-in scenario name or a .toml file")


def cmd_app(args: argparse.Namespace) -> int:
    from .main import main as app_main  # only this command pulls in viser

    app_main(host=args.host, port=args.port, scenario=args.scenario)
    return 0


def _publishing_probe(scenario: str, duration_s: float) -> dict:
    from .publish_probe import measure  # imports the app's panels: only when the benchmark runs

    return measure(scenario, duration_s)


def main(argv: list[str] | None = None) -> int:
    register_probe("publishing", _publishing_probe)
    return core_cli.main(argv, extra_commands=[("app", add_app_parser, cmd_app)])


if __name__ == "__main__":
    sys.exit(main())
