"""The event pipeline on a real DVS128 recording: events → noise filter → transitions → speed
classes → clusters → active visual features, in 1 ms packets, printed every 0.5 s.

    .venv/bin/python examples/pipeline_on_recording.py [FILE] [--tau1-ms 5 --tau2-ms 60]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import evservo
from evservo.pipeline import ClassifyConfig

DEFAULT_FILE = Path(__file__).resolve().parents[2] / "shared/data/dvs128/DVS128-2017-03-21-short.aedat"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file", nargs="?", type=Path, default=DEFAULT_FILE, help="AEDAT 2.0, AEDAT4 or .npz")
    ap.add_argument("--tau1-ms", type=float, default=5.0, help="band lower edge τ1 (ms): a hand-moved pen's Δt")
    ap.add_argument("--tau2-ms", type=float, default=60.0, help="band upper edge τ2 (ms)")
    ap.add_argument("--seconds", type=float, default=None, help="stop after this much of the recording")
    args = ap.parse_args(argv)

    source = evservo.open_events(args.file)  # the format is picked by content
    band = ClassifyConfig(tau1_us=round(args.tau1_ms * 1000), tau2_us=round(args.tau2_ms * 1000))
    pipeline = evservo.EventPipeline(replace(evservo.PipelineConfig(), sensor_size=source.sensor_size, classify=band))
    events = source.read()
    t0 = int(events["t"][0])
    avf_packets = 0
    for k, packet in enumerate(evservo.packets_by_time(events, 1000)):
        result = pipeline.process(packet, t_end_us=t0 + (k + 1) * 1000)  # a quiet packet moves the clock too
        avf_packets += result.avf is not None
        seconds = (k + 1) * 1e-3
        if args.seconds is not None and seconds > args.seconds:
            break
        if (k + 1) % 500 == 0:
            avf = "none" if result.avf is None else "centre ({:.0f}, {:.0f}) px".format(*result.avf.centre_px)
            print(
                f"t={seconds:5.2f} s  kept {result.filtered.size:3d}/{packet.size:3d} events, "
                f"{len(result.clusters):2d} clusters, AVF {avf}"
            )
    print(f"{events.size:,} events, {avf_packets} packets with a valid AVF")
    return avf_packets


if __name__ == "__main__":
    main()
