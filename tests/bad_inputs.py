"""Run the corpus of bad inputs (tests/bad_input_cases.py) and count what happened to them.

    .venv/bin/python tests/bad_inputs.py [--json FILE]        (or: make corpus)

Each command-line case runs ``evservo`` in this process (no start-up cost per case), in a daemon
thread joined with a timeout, with its stdout and stderr captured and its own folder as working
directory and temporary directory. Each case ends up as one of:

- **clear**: exit code 2 and a last line ``evservo CMD: error: …`` (argparse's usage line may come
  before it), no traceback; for a call, a ``ValueError``;
- **accepted**: exit code 0 (right for the cases the corpus marks valid: they must finish);
- **traceback**: any other exit code, an exception escaping, or ``Traceback`` in the output;
- **hang**: still running after :data:`CASE_TIMEOUT_S`;
- **leftover** (counted apart, on top of the above): a file in the case's folder or temporary
  directory that was not there before — after a refusal anything new, after an accepted run anything
  but its ``--out`` folder.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import shutil
import socket
import sys
import tempfile
import threading
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

CASE_TIMEOUT_S = 90.0
"""A case still running after this long is a hang (s). The slowest good case, the AEDAT4 file that makes
dv-processing spin, takes the reader's child timeout, lowered to :data:`AEDAT4_TIMEOUT_S` here."""
AEDAT4_TIMEOUT_S = 10.0
"""The isolated AEDAT4 reader's timeout during the corpus (s; 30 s in use), to keep the corpus short."""


def _files(d: Path) -> set[str]:
    return {str(p.relative_to(d)) for p in d.rglob("*")}


def _run_cli(argv: list[str]) -> tuple[int | None, str]:
    from evservo_app.cli import main

    out, err = io.StringIO(), io.StringIO()
    code: list = [None]

    def target() -> None:
        try:
            code[0] = main(argv)
        except SystemExit as exc:  # argparse
            code[0] = exc.code if isinstance(exc.code, int) else 1
        except BaseException:
            import traceback

            traceback.print_exc(file=err)
            code[0] = 1

    saved = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = out, err  # restored even when the case hangs (a hung thread then writes to ours)
    try:
        thread = threading.Thread(target=target, daemon=True)
        thread.start()
        thread.join(CASE_TIMEOUT_S)
    finally:
        sys.stdout, sys.stderr = saved
    return (None if thread.is_alive() else code[0]), out.getvalue() + err.getvalue()


def _run_call(fn, d: Path) -> tuple[str, str]:
    result: list = [None, ""]

    def target() -> None:
        try:
            fn(d)
            result[0] = "accepted"
        except ValueError as exc:
            result[:] = ["clear", str(exc)]
        except BaseException as exc:
            result[:] = ["traceback", f"{type(exc).__name__}: {exc}"]

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(CASE_TIMEOUT_S)
    return ("hang", "") if thread.is_alive() else (result[0], result[1])


def classify_cli(code: int | None, text: str) -> str:
    if code is None:
        return "hang"
    lines = [line for line in text.strip().splitlines() if line.strip()]
    if "Traceback" in text or code not in (0, 2):
        return "traceback"
    if code == 0:
        return "accepted"
    last = lines[-1] if lines else ""
    return "clear" if last.startswith("evservo") and ": error: " in last else "traceback"


def run_corpus(root: Path, only: str | None = None) -> list[dict]:
    """Run every case (those whose name contains ``only``); one result dict per case."""
    from bad_input_cases import CASES, make_files

    from evservo.io import isolated

    isolated.AEDAT4_TIMEOUT_S = AEDAT4_TIMEOUT_S
    d = root / "files"
    d.mkdir()
    make_files(d)
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    results, cwd = [], os.getcwd()
    try:
        for name, kind, what, ok in CASES:
            if only and only not in name:
                continue
            tmp = root / "tmp"
            tmp.mkdir(exist_ok=True)
            before = _files(d) | {"tmp/" + f for f in _files(tmp)}
            tempfile.tempdir, old_env = str(tmp), os.environ.get("TMPDIR")
            os.environ["TMPDIR"] = str(tmp)
            os.chdir(d)
            try:
                if kind == "cli":
                    argv = [a.format(d=d, busy_port=busy.getsockname()[1]) for a in what]
                    code, text = _run_cli(argv)
                    outcome = classify_cli(code, text)
                else:
                    outcome, text = _run_call(what, d)
            finally:
                os.chdir(cwd)
                tempfile.tempdir = None
                os.environ.pop("TMPDIR") if old_env is None else os.environ.__setitem__("TMPDIR", old_env)
            new = (_files(d) | {"tmp/" + f for f in _files(tmp)}) - before
            if ok == "accepted":
                new = {f for f in new if f != "r" and not f.startswith("r/")}
            results.append({"name": name, "expected": ok, "outcome": outcome, "leftovers": sorted(new),
                            "message": text.strip().splitlines()[-1][:300] if text.strip() else ""})  # fmt: skip
            for f in sorted(new, reverse=True):  # clean up so that the next case starts clean
                p = (tmp / f[4:]) if f.startswith("tmp/") else d / f
                p.rmdir() if p.is_dir() else p.unlink(missing_ok=True)
            shutil.rmtree(d / "r", ignore_errors=True)  # an accepted case's outputs
    finally:
        busy.close()
    return results


def counts(results: list[dict]) -> dict:
    out = {"tried": len(results)}
    for key in ("clear", "accepted", "traceback", "hang"):
        out[key] = sum(r["outcome"] == key for r in results)
    out["leftovers"] = sum(bool(r["leftovers"]) for r in results)
    out["wrong"] = [r["name"] for r in results if r["outcome"] != {"error": "clear"}.get(r["expected"], "accepted")]
    return out


def differences(results: list[dict]) -> list[str]:
    """One line per case whose outcome is not the expected one or that left files behind (none: no lines)."""
    wrong = set(counts(results)["wrong"])
    bad = [r for r in results if r["name"] in wrong or r["leftovers"]]
    lines = [f"{len(bad)} of {len(results)} cases differ from the expected outcome:"] if bad else []
    for r in bad:
        expected = {"error": "clear"}.get(r["expected"], "accepted")
        left = f", left {', '.join(r['leftovers'][:5])}" if r["leftovers"] else ""
        lines.append(f"  {r['name']}: expected {expected}, got {r['outcome']}{left} — {r['message']}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", type=Path, help="write every case's result here")
    parser.add_argument("--only", help="run only the cases whose name contains this")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="evservo-corpus-") as tmp:
        results = run_corpus(Path(tmp), args.only)
    for r in results:
        flag = "" if r["name"] not in counts([r])["wrong"] and not r["leftovers"] else "  <-- WRONG"
        print(f"{r['outcome']:9} {r['name'][:60]:60} {r['message'][:110]}{flag}")
    c = counts(results)
    print(json.dumps(c, indent=1))
    for line in differences(results):
        print(line)
    if args.json:
        args.json.write_text(json.dumps({"counts": c, "results": results}, indent=1) + "\n")
    return 0 if not c["wrong"] and not c["leftovers"] else 1


if __name__ == "__main__":
    sys.exit(main())
