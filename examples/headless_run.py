"""A headless sudden start, once per mode: how far the target gets from its desired place, and when
the arm responds.

    .venv/bin/python examples/headless_run.py [--speed 0.5] [--duration 3.0]
"""

from __future__ import annotations

import argparse

import evservo


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=0.5, help="the robot's top speed (m/s)")
    ap.add_argument("--duration", type=float, default=3.0, help="simulated seconds per run")
    args = ap.parse_args(argv)

    summaries = []
    for mode in ("auto", "events", "classical"):
        scenario = evservo.load_scenario("sudden-start").with_overrides(
            mode=mode, speed_m_s=args.speed, duration_s=args.duration
        )
        s = evservo.run_scenario(scenario, speed_m_s=args.speed).summary
        latency = "none" if s["response_latency_s"] is None else f"{1000 * s['response_latency_s']:.0f} ms"
        print(
            f"{mode:9s} lost={s['lost']!s:5} max error {s['max_error_px']:5.1f} px, "
            f"rms {s['rms_error_px']:5.1f} px, response {latency}, real-time factor {s['rtf']:.2f}"
        )
        summaries.append(s)
    return summaries


if __name__ == "__main__":
    main()
