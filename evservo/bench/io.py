"""Read and write speed of the event file formats: ``python -m evservo.bench io``.

On the real DVS128 recording ``../shared/data/dvs128/DVS128-2017-03-21-short.aedat``
(skipped with a message when absent): reads it as AEDAT 2.0, writes it to AEDAT4 and to
evservo ``.npz`` in a temporary directory, reads each back (checking the events are
identical), and prints events per second (best of ``--repeat`` runs, wall clock) and the
file sizes. Figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from ..events import DVS128
from ..io import open_events, read_aedat2, read_aedat4, read_npz, write_aedat4, write_npz

ROOT = Path(__file__).resolve().parents[2]
RECORDING = ROOT.parent / "shared" / "data" / "dvs128" / "DVS128-2017-03-21-short.aedat"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--recording", type=Path, default=RECORDING, help="a DVS128 AEDAT 2.0 file")
    parser.add_argument("--repeat", type=int, default=5, help="runs per figure; the best is printed")


def _best_seconds(action, repeat: int) -> tuple[float, object]:
    best, result = float("inf"), None
    for _ in range(max(repeat, 1)):
        t0 = time.perf_counter()
        result = action()
        best = min(best, time.perf_counter() - t0)
    return best, result


def measure_io(recording: Path, repeat: int) -> tuple[int, list[tuple[str, float, int]]]:
    """Best-of-``repeat`` wall seconds of each read/write on ``recording``: ``(n_events, rows)``
    with rows ``(operation, seconds, file bytes)``; each written file is read back and checked."""
    size = recording.stat().st_size
    seconds, events = _best_seconds(lambda: read_aedat2(recording), repeat)
    rows = [("read AEDAT 2.0", seconds, size)]
    seconds, _ = _best_seconds(lambda: sum(c.size for c in open_events(recording)), repeat)
    rows.append(("read AEDAT 2.0 in chunks (open_events)", seconds, size))
    with tempfile.TemporaryDirectory(prefix="evservo-io-bench-") as tmp:
        for name, write, read, path in (
            ("AEDAT4", write_aedat4, lambda q: read_aedat4(q)[0], Path(tmp) / "r.aedat4"),
            ("npz", write_npz, lambda q: read_npz(q)[0], Path(tmp) / "r.npz"),
        ):
            seconds, _ = _best_seconds(lambda w=write, q=path: w(q, events, DVS128), repeat)
            rows.append((f"write {name}", seconds, path.stat().st_size))
            seconds, back = _best_seconds(lambda r=read, q=path: r(q), repeat)
            if not np.array_equal(back, events):
                raise RuntimeError(f"{name} round trip changed the events")
            rows.append((f"read {name}", seconds, path.stat().st_size))
    return int(events.size), rows


def run(args: argparse.Namespace) -> None:
    if not args.recording.is_file():
        print(f"skipped: recording {args.recording} not found (../shared/data/dvs128 is absent)")
        return
    n, rows = measure_io(args.recording, args.repeat)
    print(f"events: {n:,} from {args.recording.name} ({args.recording.stat().st_size:,} B)")
    for label, seconds, size in rows:
        print(f"{label:<42} {n / seconds / 1e6:8.2f} Meps  {seconds * 1e3:8.2f} ms  file {size:>10,} B")
