"""The sweep's folder reads back only what it wrote: a record of the wrong shape is run again with a warning
naming it, a ``records`` that is a file is one clear error, and a killed sweep's temporary files are cleaned."""

from __future__ import annotations

import json
import logging
import subprocess
import sys

import pytest

from evservo.runs.store import SweepStore, make_row

KEY = "0123abcd"


def good_record() -> dict:
    return {"key": KEY, "params": {"mode": "auto"}, "status": "ok", "error": None, "summary": {"lost": False}}


def test_a_record_it_wrote_is_read_back_as_finished(tmp_path):
    store = SweepStore(tmp_path)
    store.save(good_record())
    rec = store.finished(KEY, traces=False)
    assert rec == good_record() and make_row({"mode": "auto"}, rec)["lost"] is False


@pytest.mark.parametrize(
    "text, why",
    [
        ("[]", "a JSON list, not an object"),
        ('{"status": "ok"}', "its key is None"),
        (json.dumps({"key": KEY, "status": "ok", "summary": "fine"}), "its summary is a str, not an object"),
        (json.dumps({"key": KEY, "status": "done", "summary": {}}), "its status is 'done'"),
        (json.dumps({"key": "other", "status": "ok", "summary": {}}), "its key is 'other'"),
        ('"ok"', "a JSON str, not an object"),
        ("{not json", "unreadable: "),
    ],
)
def test_a_record_of_the_wrong_shape_runs_again_with_a_warning_naming_it(tmp_path, caplog, text, why):
    store = SweepStore(tmp_path)
    path = store.records / f"{KEY}.json"
    path.write_text(text)
    with caplog.at_level(logging.WARNING, logger="evservo.runs.store"):
        assert store.finished(KEY, traces=False) is None
    (message,) = [r.getMessage() for r in caplog.records]
    assert str(path) in message and why in message and "the run goes again" in message, message


def test_records_being_a_file_is_one_clear_error(tmp_path):
    (tmp_path / "records").write_text("not a folder")
    with pytest.raises(ValueError, match=r"records is not a directory \(the sweep keeps its records there\)"):
        SweepStore(tmp_path)


def test_the_temporary_files_of_a_killed_sweep_are_removed_and_a_live_ones_kept(tmp_path):
    import os

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait(30)
    (tmp_path / "records").mkdir()
    stale = tmp_path / "records" / f".{KEY}.json.{dead.pid}.x1y2.partial"
    live = tmp_path / "records" / f".{KEY}.json.{os.getpid()}.z3w4.partial"
    stale.write_text("{")
    live.write_text("{")
    SweepStore(tmp_path)
    assert sorted(p.name for p in (tmp_path / "records").iterdir()) == [live.name]


def test_a_second_sweep_on_the_same_folder_is_refused_naming_the_first(tmp_path, capsys):
    from evservo.cli import main
    from evservo.runs.store import sweep_lock

    grid = tmp_path / "g.toml"
    grid.write_text('scenario = "sudden-start"\nduration_s = 0.1\n[grid]\nmode = ["auto"]\n')
    out = tmp_path / "sw"
    with sweep_lock(out):  # the first sweep, still running
        assert main(["sweep", str(grid), "--out", str(out), "--workers", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"evservo sweep: error: --out {out}: another sweep (process {__import__('os').getpid()}) is running on "
        "this folder; wait for it to finish (then this one reuses its runs) or give another --out"
    )
    assert not out.exists()  # the first one wrote nothing, and left nothing
