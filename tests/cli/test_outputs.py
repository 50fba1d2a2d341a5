"""Outputs of the command line: checked before a run (results are never lost to a bad --out or
--record), written atomically, and never half-written — not after an exception, Ctrl-C, SIGTERM,
and not readable as a recording even after SIGKILL."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from evservo.cli import main
from evservo.events import DVS128, EVENT_DTYPE
from evservo.io import atomic_write, open_events
from evservo.io.atomic import is_partial_name

pytestmark = pytest.mark.timeout(300)


def everything_under(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.fixture
def no_run(monkeypatch):
    """Fail the test if a run starts: these refusals must come before it."""

    def boom(*args, **kwargs):
        raise AssertionError("the run started before its outputs were checked")

    monkeypatch.setattr("evservo.runs.run.run_scenario", boom)
    monkeypatch.setattr("evservo.runs.compare.compare_row", boom)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--out", "{tmp}/a_file"], r"--out .*a_file is a file, not a directory"),
        (["--out", "/proc/evservo-out"], r"--out /proc/evservo-out cannot be written"),
        (["--out", "{tmp}/a_file/below"], r"--out .*below cannot be created: .*a_file is a file"),
        (["--record", "{tmp}/missing/ev.npz", "--out", "{tmp}/o"], r"--record .*ev.npz: directory .*missing does not"),
        (["--record", "{tmp}/sub", "--out", "{tmp}/o"], r"--record .*sub: unknown suffix ''"),
        (["--record", "{tmp}/dir.npz", "--out", "{tmp}/o"], r"--record .*dir.npz is a directory"),
        (["--record", "{tmp}/.ev.npz.123.abc.partial.npz", "--out", "{tmp}/o"], r"reserved for unfinished"),
        (["--duration", "1e300", "--out", "{tmp}/o"], r"duration_s must be > 0 and at most 3600 s"),
    ],
)
def test_run_refuses_bad_outputs_before_the_run(tmp_path, capsys, no_run, argv, message):
    (tmp_path / "a_file").write_text("not a directory")
    (tmp_path / "sub").mkdir()
    (tmp_path / "dir.npz").mkdir()
    before = everything_under(tmp_path)
    assert main(["run", "sudden-start", *[a.format(tmp=tmp_path) for a in argv]]) == 2
    err = capsys.readouterr().err
    assert err.startswith("evservo run: error: ") and "Traceback" not in err
    assert __import__("re").search(message, err), err
    assert everything_under(tmp_path) == before


def test_compare_and_replay_refuse_a_file_as_out_before_running(tmp_path, capsys, no_run, short_recording):
    (tmp_path / "a_file").write_text("x")
    assert main(["compare", "sudden-start", "--speeds", "0.3", "--out", str(tmp_path / "a_file")]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["replay", str(short_recording), "--out", str(tmp_path / "a_file"), "--no-progress"]) == 2
    assert "is a file, not a directory" in capsys.readouterr().err


def test_write_outputs_is_atomic(tmp_path, monkeypatch):
    from evservo.runs import run as run_module

    result = run_module.RunResult(run_module.Trace({"time_s": np.arange(3.0)}), {"lost": False})

    def fail(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(run_module.np, "savez_compressed", fail)
    with pytest.raises(OSError, match="No space left"):
        run_module.write_outputs(result, tmp_path / "out", plots=False)
    assert everything_under(tmp_path) == ["out"]  # no trace.npz, empty or not, and no temporary file


CHILD = textwrap.dedent(
    """
    import sys, time
    from evservo.cli.safety import Terminated, terminate_cleanly
    from evservo.io import atomic_write
    try:
        with terminate_cleanly(), atomic_write(sys.argv[1], suffix=".npz") as tmp:
            tmp.write_bytes(b"PK\\x03\\x04 half a file")
            print("writing", flush=True)
            time.sleep(60)
    except Terminated:
        sys.exit(143)
    """
)


def start_writer(target: Path) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(target)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "writing"
    return proc


def test_sigterm_during_a_write_leaves_nothing(tmp_path):
    proc = start_writer(tmp_path / "events.npz")
    assert any(is_partial_name(p) for p in tmp_path.iterdir())  # mid-write: the temporary file exists
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(30) == 143
    assert everything_under(tmp_path) == []


def test_after_sigkill_the_leftover_is_refused_as_a_recording_and_cleaned_by_the_next_write(tmp_path):
    proc = start_writer(tmp_path / "events.npz")
    proc.kill()
    proc.wait(30)
    (leftover,) = tmp_path.iterdir()
    with pytest.raises(ValueError, match=r"unfinished temporary file of an interrupted write"):
        open_events(leftover)
    with atomic_write(tmp_path / "events.npz") as tmp:
        tmp.write_bytes(b"complete")
    assert everything_under(tmp_path) == ["events.npz"]


def test_sigterm_during_evservo_run_exits_143_and_leaves_no_output(tmp_path):
    out, rec = tmp_path / "out", tmp_path / "events.aedat4"
    cmd = [sys.executable, "-m", "evservo.cli", "run", "sudden-start", "--duration", "30"]
    proc = subprocess.Popen(
        [*cmd, "--out", str(out), "--record", str(rec)], stderr=subprocess.PIPE, text=True, cwd=tmp_path
    )
    seen = ""
    while "sim s" not in seen:  # tqdm's bar: the run is under way
        seen += proc.stderr.read(1)
        assert proc.poll() is None, seen
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    err = proc.stderr.read()
    assert proc.wait(60) == 143
    assert "evservo run: terminated (SIGTERM); no output was left half-written" in err
    assert everything_under(tmp_path) == []
    assert not any(".partial" in name for name in os.listdir(tmp_path))


def test_a_valid_recording_is_still_read_after_all_this(tmp_path):
    from evservo.io import write_events

    ev = np.zeros(3, EVENT_DTYPE)
    ev["t"] = [1, 2, 3]
    path = write_events(tmp_path / ".hidden.npz", ev, DVS128)  # a hidden name alone is not a partial one
    assert open_events(path).read().size == 3
