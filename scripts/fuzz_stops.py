"""Send SIGTERM or Ctrl-C to ``evservo run`` at random moments and count how each run ended.

Each trial runs ``evservo run sudden-start --duration D --no-plots`` in this process (through
:func:`evservo.cli.main`, so its handlers are the command line's) and sends this process the signal
after a random delay, uniform in [``--min-delay``, ``--max-delay``] wall seconds. A run the signal
reached before its end must end with 143 (SIGTERM) or 130 (Ctrl-C); a run that ended first ends with 0
and does not count. Prints one line per trial that ended otherwise, then the counts::

    python scripts/fuzz_stops.py --trials 100 --seed 3              # SIGTERM, 2 sim s per run
    python scripts/fuzz_stops.py --trials 40 --signal INT --seed 4  # Ctrl-C

Before the command line re-raised a stop whose exception was lost (see :mod:`evservo.cli.safety`),
SIGTERM sent during a run could come back as numba's ``SystemError`` (a traceback) or as a run that went
on to its end and exited 0 (CI at stop 28).
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import io
import os
import random
import signal
import tempfile
import threading
import time

EXPECTED = {"TERM": 143, "INT": 130}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--signal", choices=sorted(EXPECTED), default="TERM")
    ap.add_argument("--duration", type=float, default=2.0, help="simulated seconds per run")
    ap.add_argument("--min-delay", type=float, default=0.3, help="wall s (the first steps come after the setup)")
    ap.add_argument("--max-delay", type=float, default=2.0, help="wall s")
    args = ap.parse_args(argv)
    from evservo.cli import main as evservo

    signum = getattr(signal, f"SIG{args.signal}")
    signal.signal(signal.SIGTERM, lambda *_: None)  # a SIGTERM that comes after a run is dropped
    signal.signal(signal.SIGINT, signal.default_int_handler)  # as from a terminal (a background job ignores it)
    run = ["run", "sudden-start", "--duration", f"{args.duration:g}", "--no-plots", "--out"]
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        evservo([*run, tempfile.mkdtemp()])  # compile or load the kernels first
    rng, counts = random.Random(args.seed), collections.Counter()
    for _ in range(args.trials):
        delay = rng.uniform(args.min_delay, args.max_delay)
        timer = threading.Timer(delay, os.kill, (os.getpid(), signum))
        err = io.StringIO()
        t0 = time.perf_counter()
        timer.start()
        try:
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
                code: int | str = evservo([*run, tempfile.mkdtemp()])
        except BaseException as exc:  # noqa: BLE001 (what escaped the command line is the finding)
            code = type(exc).__name__
        reached = time.perf_counter() - t0 > delay
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C that comes after the run is dropped
            timer.join()
        except KeyboardInterrupt:  # one that came right as the run ended
            timer.join()
        signal.signal(signal.SIGINT, signal.default_int_handler)
        if not reached:
            counts["ended before the signal"] += 1
        elif code == EXPECTED[args.signal]:
            counts[f"stopped with {code}"] += 1
        else:
            counts[f"ended with {code}"] += 1
            print(f"delay {delay:.3f} s: ended with {code}; {err.getvalue().strip()[-300:]!r}", flush=True)
    print(dict(counts))
    return 0 if all(k.startswith(("stopped", "ended before")) for k in counts) else 1


if __name__ == "__main__":
    raise SystemExit(main())
