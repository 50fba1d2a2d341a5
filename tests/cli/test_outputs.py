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
    assert everything_under(tmp_path) == []  # no trace.npz, empty or not, no folder and no temporary file


def small_result(**summary):
    from evservo.runs import run as run_module

    base = {"lost": False, "mode": "avf", "rms_error_px": 1.0, "max_error_px": 2.0, "response_latency_s": None}
    base |= {"stage_switch_times_s": [], "sim_time_s": 1.0, "wall_time_s": 1.0, "rtf": 1.0, "oscillating": None}
    events = np.zeros(2, EVENT_DTYPE)
    return run_module.RunResult(run_module.Trace({"time_s": np.arange(3.0)}), base | summary, events)


def earlier_run(out: Path) -> dict[str, bytes]:
    """An earlier run's whole set in ``out`` (as the code before output sets wrote it: no manifest)."""
    out.mkdir(parents=True)
    for name in ("trace.npz", "summary.json", "error.png", "features.png", "dt_histograms.png"):
        (out / name).write_bytes(b"old " + name.encode())
    return {p.name: p.read_bytes() for p in out.iterdir()}


def test_outputs_replace_an_earlier_set_whole(tmp_path):
    from evservo.io.atomic import MANIFEST
    from evservo.runs.run import write_outputs

    out = tmp_path / "out"
    earlier_run(out)
    written = write_outputs(small_result(), out, plots=False)
    assert sorted(p.name for p in written) == ["summary.json", "trace.npz"]
    assert sorted(os.listdir(out)) == [MANIFEST, "summary.json", "trace.npz"]  # no PNG of the earlier run left
    assert everything_under(tmp_path) == ["out", f"out/{MANIFEST}", "out/summary.json", "out/trace.npz"]


def test_a_failure_while_writing_leaves_the_earlier_set_as_it_was(tmp_path, monkeypatch):
    from evservo.runs import plots
    from evservo.runs.run import write_outputs

    out = tmp_path / "out"
    before = earlier_run(out)

    def fail(result, out_dir):
        (Path(out_dir) / "error.png").write_bytes(b"new, half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(plots, "plot_run", fail)
    with pytest.raises(OSError, match="No space left"):
        write_outputs(small_result(), out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # not a mix of two runs
    assert everything_under(tmp_path) == ["out", *sorted(f"out/{n}" for n in before)]


def test_a_link_to_the_out_folder_is_followed_not_replaced(tmp_path):
    from evservo.runs.run import write_outputs

    real = tmp_path / "real"
    earlier_run(real)
    (tmp_path / "link").symlink_to(real)
    write_outputs(small_result(), tmp_path / "link", plots=False)
    assert (tmp_path / "link").is_symlink() and (real / "trace.npz").read_bytes().startswith(b"PK")


KILLED_WRITER = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from evservo.io.atomic import output_set
    with output_set(sys.argv[1]) as stage:
        (Path(stage) / "trace.npz").write_bytes(b"new")
        (Path(stage) / "summary.json").write_bytes(b"new")
        print("writing", flush=True)
        time.sleep(60)
    """
)


def test_a_kill_while_writing_leaves_the_earlier_set_and_the_next_run_cleans_up(tmp_path):
    from evservo.io.atomic import output_set

    out = tmp_path / "out"
    before = earlier_run(out)
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(out)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "writing"
    proc.kill()
    proc.wait(30)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    (staged,) = [p for p in tmp_path.iterdir() if p != out]
    assert is_partial_name(staged) and staged.is_dir()
    with output_set(out) as stage:
        (stage / "summary.json").write_text("{}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # the dead run's staged set is gone


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda t: (t / "o").symlink_to(t / "nowhere"), r"o is a symbolic link to .*nowhere.*dangling link"),
        (lambda t: (t / "o").symlink_to(t / "o"), r"o is a symbolic link that loops"),
        (lambda t: (t / "up").symlink_to(t / "gone"), r"up is a symbolic link to .*gone.*dangling"),
        (lambda t: (t / "o").mkdir() or (t / "o" / "notes.txt").write_text("mine"), r"holds notes.txt, not the"),
        (lambda t: (t / "o").mkdir() or (t / "o" / "sub").mkdir(), r"holds sub, not the outputs of an earlier"),
    ],
    ids=["dangling link", "link loop", "dangling link above", "foreign file", "foreign folder"],
)
def test_run_refuses_an_out_it_could_not_write_through_before_the_run(tmp_path, capsys, no_run, make, message):
    make(tmp_path)
    out = tmp_path / ("up/o" if (tmp_path / "up").is_symlink() else "o")
    before = everything_under(tmp_path)
    assert main(["run", "sudden-start", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("evservo run: error: --out ") and "Traceback" not in err
    assert __import__("re").search(message, err), err
    assert everything_under(tmp_path) == before


def test_run_and_replay_refuse_an_out_without_room_for_their_outputs(tmp_path, capsys, no_run, monkeypatch):
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage(10**9, 10**9 - 1000, 1000))
    assert main(["run", "sudden-start", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "need about" in err and "0.0 MB are free" in err, err
    (tmp_path / "e.npz").write_bytes(b"x")
    assert main(["replay", str(tmp_path / "e.npz"), "--no-progress", "--out", str(tmp_path / "o")]) == 2
    assert "need about 5.0 MB and only 0.0 MB are free" in capsys.readouterr().err
    assert everything_under(tmp_path) == ["e.npz"]


def test_a_run_whose_out_fails_at_the_end_keeps_its_outputs_in_a_named_fallback(tmp_path, capsys, monkeypatch):
    out = tmp_path / "o"

    def run_then_break_out(*args, **kwargs):
        out.write_text("a file where the folder was")  # the folder became unwritable during the run
        return small_result()

    monkeypatch.setattr("evservo.runs.run.run_scenario", run_then_break_out)
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    code = main(["run", "sudden-start", "--no-plots", "--out", str(out), "--record", str(tmp_path / "ev.npz")])
    err = capsys.readouterr().err.strip().splitlines()[-1]  # after the progress bar
    assert code == 3, err
    pattern = r"evservo run: error: could not write the outputs to .*o \(.*\); they were saved to (\S+) instead"
    m = __import__("re").fullmatch(pattern + r" \(3 files\): move them where you want them", err)
    assert m, err
    saved = Path(m[1])
    assert saved.parent.parent == tmp_path / "tmp"
    assert sorted(os.listdir(saved)) == [".evservo-outputs.json", "ev.npz", "summary.json", "trace.npz"]
    assert out.read_text() == "a file where the folder was"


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
    assert proc.wait(60) == 143, err
    assert "evservo run: terminated (SIGTERM); no output was left half-written" in err
    assert everything_under(tmp_path) == []
    assert not any(".partial" in name for name in os.listdir(tmp_path))


def test_a_valid_recording_is_still_read_after_all_this(tmp_path):
    from evservo.io import write_events

    ev = np.zeros(3, EVENT_DTYPE)
    ev["t"] = [1, 2, 3]
    path = write_events(tmp_path / ".hidden.npz", ev, DVS128)  # a hidden name alone is not a partial one
    assert open_events(path).read().size == 3


def test_a_run_whose_outputs_cannot_be_saved_anywhere_says_so_in_one_line_with_its_own_code(
    tmp_path, capsys, monkeypatch
):
    out = tmp_path / "o"

    def run_then_break_out(*args, **kwargs):
        out.write_text("a file where the folder was")
        return small_result()

    def no_tmp(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("evservo.runs.run.run_scenario", run_then_break_out)
    monkeypatch.setattr("tempfile.mkdtemp", no_tmp)
    assert main(["run", "sudden-start", "--no-plots", "--out", str(out)]) == 4
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("evservo run: error: could not write the outputs to ") and "Traceback" not in err
    assert "nor to the temporary directory (No space left on device); the run's results are lost" in err


@pytest.mark.parametrize("link", ["dangling", "loop"])
def test_sweep_refuses_a_dangling_or_looping_out_before_any_run(tmp_path, capsys, link):
    out = tmp_path / "o"
    out.symlink_to(tmp_path / "nowhere" if link == "dangling" else out)
    grid = tmp_path / "g.toml"
    grid.write_text('scenario = "sudden-start"\n[grid]\nmode = ["auto"]\n')
    assert main(["sweep", str(grid), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"evservo sweep: error: --out {out}: {out} is a symbolic")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.toml", "o"]
