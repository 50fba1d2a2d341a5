"""Check that the closed loop's output is bit-identical to a stored baseline (for pure speed-ups).

For every mode × stage-2 source × scenario in :data:`CASES`, a short headless run through
:func:`evservo.runs.run.run_scenario` stores: its trace arrays (exact bytes), its summary (the
timing and wall-clock keys left out) and one SHA-256 per step over the whole snapshot (every field
but the wall-time ones, arrays by dtype, shape and bytes, floats by their bits).

    python scripts/check_identical.py record BASELINE_DIR   # on the untouched code: the baseline
    python scripts/check_identical.py check BASELINE_DIR    # after a change: compare, exit 1 on any difference

``check`` never rewrites the baseline; it reports the first differing step and trace key per case.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import struct
import sys
from pathlib import Path

import numpy as np

from evservo.loop import builtin
from evservo.runs import run as run_module

MODES = ("auto", "events", "classical")
SOURCES = ("avf", "tracker")
SCENARIOS = ("sudden-start", "sudden-start-textured", "stop-and-go", "line")
CASES = [(sc, m, s) for sc in SCENARIOS for m in MODES for s in SOURCES]
DURATION_S = 1.2
WALL_TIME_FIELDS = {"timing_s", "timing_total_s", "rtf_steps_only"}
WALL_TIME_SUMMARY_KEYS = {"wall_time_s", "rtf", "rtf_steps_only", "timing_s", "wall_in_steps_s"}


def feed(h, obj) -> None:
    """Feed ``obj`` into the hash ``h``, exactly: type tags, array bytes, float bits."""
    if obj is None:
        h.update(b"N")
    elif isinstance(obj, bool | np.bool_):
        h.update(b"B1" if obj else b"B0")
    elif isinstance(obj, int | np.integer):
        h.update(b"I" + str(int(obj)).encode())
    elif isinstance(obj, float | np.floating):
        h.update(b"F" + struct.pack("<d", float(obj)))
    elif isinstance(obj, str):
        h.update(b"S" + obj.encode() + b"\0")
    elif isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        h.update(b"A" + str(a.dtype.descr).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    elif isinstance(obj, dict):
        h.update(b"D")
        for k in sorted(obj, key=str):
            feed(h, k)
            feed(h, obj[k])
    elif isinstance(obj, list | tuple):
        h.update(b"L" + str(len(obj)).encode())
        for v in obj:
            feed(h, v)
    elif dataclasses.is_dataclass(obj):
        h.update(b"C" + type(obj).__name__.encode())
        for f in dataclasses.fields(obj):
            if f.name in WALL_TIME_FIELDS:
                continue
            feed(h, f.name)
            feed(h, getattr(obj, f.name))
    else:
        raise TypeError(f"cannot hash {type(obj).__name__}")


def snapshot_hash(snap) -> str:
    h = hashlib.sha256()
    feed(h, snap)
    return h.hexdigest()


class HashingRecorder(run_module.TraceRecorder):
    """The run's own recorder, hashing each snapshot as it is added."""

    last = None

    def __init__(self) -> None:
        super().__init__()
        self.hashes: list[str] = []
        HashingRecorder.last = self

    def add(self, snap) -> None:
        self.hashes.append(snapshot_hash(snap))
        super().add(snap)


def run_case(scenario: str, mode: str, source: str):
    run_module.TraceRecorder = HashingRecorder
    sc = builtin(scenario).with_overrides(mode=mode, source=source)
    result = run_module.run_scenario(sc, duration_s=DURATION_S)
    summary = {k: v for k, v in result.summary.items() if k not in WALL_TIME_SUMMARY_KEYS}
    return result.trace.arrays, summary, HashingRecorder.last.hashes


def case_name(scenario: str, mode: str, source: str) -> str:
    return f"{scenario}__{mode}__{source}"


def record(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for case in CASES:
        arrays, summary, hashes = run_case(*case)
        name = case_name(*case)
        np.savez(out / f"{name}.npz", **arrays)
        (out / f"{name}.json").write_text(json.dumps({"summary": summary, "hashes": hashes}, indent=1))
        print(f"recorded {name}: {len(hashes)} steps", flush=True)


def check(base: Path) -> bool:
    ok = True
    for case in CASES:
        name = case_name(*case)
        arrays, summary, hashes = run_case(*case)
        ref = json.loads((base / f"{name}.json").read_text())
        problems = []
        with np.load(base / f"{name}.npz") as ref_arrays:
            if set(ref_arrays.files) != set(arrays):
                problems.append(f"trace keys {sorted(set(ref_arrays.files) ^ set(arrays))}")
            for k in ref_arrays.files:
                a, b = ref_arrays[k], np.asarray(arrays.get(k))
                if a.dtype != b.dtype or a.shape != b.shape or a.tobytes() != b.tobytes():
                    problems.append(f"trace[{k}]")
        if json.loads(json.dumps(summary)) != ref["summary"]:
            diff = [k for k in ref["summary"] if ref["summary"][k] != json.loads(json.dumps(summary)).get(k)]
            problems.append(f"summary {diff}")
        if hashes != ref["hashes"]:
            first = next((i for i, (a, b) in enumerate(zip(hashes, ref["hashes"], strict=False)) if a != b), None)
            problems.append(f"snapshot hashes (first differing step {first}, steps {len(hashes)}/{len(ref['hashes'])})")
        verdict = "DIFF" if problems else "OK  "
        print(f"{verdict} {name}" + (": " + ", ".join(problems) if problems else ""), flush=True)
        ok &= not problems
    return ok


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("action", choices=("record", "check"))
    p.add_argument("baseline", type=Path)
    a = p.parse_args()
    if a.action == "record":
        record(a.baseline)
        return 0
    ok = check(a.baseline)
    print("all bit-identical" if ok else "DIFFERENCES FOUND")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
