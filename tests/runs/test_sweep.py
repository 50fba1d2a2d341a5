"""Sweeps on a local Dask cluster: the same summaries as `evservo run`, resuming, failures as rows,
an interrupted sweep keeps what it finished.

Runs are short (0.3–0.7 simulated s; the sudden start's robot sets off at 0.5 s) and grids tiny.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace

import pyarrow.parquet as pq
import pytest

from evservo.cli import main
from evservo.runs.engine import dask_client
from evservo.runs.grid import Grid
from evservo.runs.store import SweepStore
from evservo.runs.sweep import TIMING_KEYS, _execute, execute_run, plan_runs, run_sweep

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def client():
    with dask_client(workers=2) as c:
        yield c


def _untimed(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in TIMING_KEYS}


def test_a_two_worker_sweep_gives_the_summaries_of_evservo_run_bit_for_bit(tmp_path, capsys):
    grid = Grid(
        "sudden-start", axes={"mode": ["events", "classical"], "speed_m_s": [0.4]}, seeds=(0, 3), duration_s=0.7
    )
    result = run_sweep(grid, tmp_path / "sweep", workers=2, progress=False)
    assert (result.total, result.ran, result.cached, result.failed) == (4, 4, 0, 0)
    table = pq.read_table(tmp_path / "sweep" / "results.parquet").to_pylist()
    assert [(r["mode"], r["seed"]) for r in table] == [("events", 0), ("events", 3), ("classical", 0), ("classical", 3)]
    store = SweepStore(tmp_path / "sweep")
    moved = 0
    for row in table:
        out = tmp_path / f"run-{row['mode']}-{row['seed']}"
        argv = [
            "run",
            "sudden-start",
            "--mode",
            row["mode"],
            "--speed",
            "0.4",
            "--seed",
            str(row["seed"]),
            "--duration",
            "0.7",
            "--out",
            str(out),
            "--no-plots",
        ]
        assert main(argv) == 0
        alone = json.loads((out / "summary.json").read_text())
        swept = store.record(row["key"])["summary"]
        assert json.dumps(_untimed(swept), sort_keys=True) == json.dumps(_untimed(alone), sort_keys=True)
        for k in ("max_error_px", "rms_error_px", "lost", "steps", "camera_reversals"):
            assert row[k] == alone[k], k  # the table's cells are the run's own figures
        moved += alone["response_latency_s"] is not None
    assert moved >= 1, "the runs should reach past the robot's start for the comparison to mean something"
    assert len({r["worker"] for r in table}) == 2, "both workers should have run something"


def test_a_second_invocation_runs_nothing_and_a_changed_value_only_its_runs(tmp_path, client):
    out = tmp_path / "s"
    grid = Grid("sudden-start", axes={"mode": ["events", "classical"]}, seeds=(0, 1), duration_s=0.3)
    first = run_sweep(grid, out, client=client, progress=False, echo=lambda _: None)
    assert (first.ran, first.cached) == (4, 0)
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "records").iterdir()}
    lines: list[str] = []
    again = run_sweep(grid, out, client=client, progress=False, echo=lines.append)
    assert (again.ran, again.cached, again.failed) == (0, 4, 0)
    assert "4 cached" in lines[0] and "0 to run" in lines[0]
    assert {p.name: p.stat().st_mtime_ns for p in (out / "records").iterdir()} == stamps
    changed = replace(grid, axes={"mode": ["events", "auto"]})
    third = run_sweep(changed, out, client=client, progress=False, echo=lambda _: None)
    assert (third.ran, third.cached) == (2, 2)
    assert sorted({r["mode"] for r in third.rows}) == ["auto", "events"]  # the table is this grid's
    assert len(list((out / "records").iterdir())) == 6  # the classical records stay, for a later sweep
    forced = run_sweep(changed, out, client=client, progress=False, echo=lambda _: None, force=True)
    assert (forced.ran, forced.cached) == (4, 0)


def test_a_run_that_raises_is_a_row_with_its_error_and_the_sweep_goes_on(tmp_path, client):
    specs = plan_runs(Grid("sudden-start", axes={"mode": ["events", "classical"]}, duration_s=0.2))
    specs[1] = replace(specs[1], version="0+elsewhere")  # the worker refuses a run planned on another version
    store, rows = SweepStore(tmp_path), {}
    failed = _execute(client, specs, [0, 1], store, rows, progress=False, table_every_s=30.0)
    assert failed == 1
    assert rows[0]["status"] == "ok" and rows[0]["error"] is None and rows[0]["max_error_px"] is not None
    assert rows[1]["status"] == "failed" and "planned on 0+elsewhere" in rows[1]["error"]
    assert "max_error_px" not in rows[1]
    assert store.finished(specs[1].key, traces=False) is None  # a failed run runs again next time
    assert store.record(specs[1].key)["traceback"].startswith("Traceback")


def test_execute_run_turns_any_exception_into_a_failed_record():
    spec = plan_runs(Grid("sudden-start", duration_s=0.1))[0]
    record, trace = execute_run(replace(spec, scenario=None))
    assert record["status"] == "failed" and record["error"].startswith("AttributeError") and trace is None


def test_traces_are_kept_beside_the_records(tmp_path, client):
    grid = Grid("arm-still", duration_s=0.2)
    res = run_sweep(grid, tmp_path, client=client, traces=True, progress=False, echo=lambda _: None)
    key = res.rows[0]["key"]
    import numpy as np

    with np.load(tmp_path / "traces" / f"{key}.npz") as tr:
        assert tr["time_s"].size == res.rows[0]["steps"]


def test_an_interrupted_sweep_keeps_its_finished_runs_and_resumes(tmp_path, client):
    grid_file = tmp_path / "grid.toml"
    grid_file.write_text('scenario = "sudden-start"\nduration_s = 0.6\nseeds = [0, 1, 2, 3, 4, 5]\n')
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "evservo.cli",
            "sweep",
            str(grid_file),
            "--out",
            str(out),
            "--workers",
            "1",
            "--no-progress",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a shell without job control starts background jobs with SIGINT ignored, which Python and its
        # children inherit (then Ctrl-C never reaches the sweep): the child gets the default back
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 120
        while not (out / "records").is_dir() or not any((out / "records").glob("*.json")):
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read() if proc.poll() else "slow"
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "run the same command to resume" in err
    assert "Traceback" not in err, err  # one line, no Dask heartbeat or comm tracebacks (issue 22)
    kept = len(list((out / "records").glob("*.json")))
    table = pq.read_table(out / "results.parquet").to_pylist()
    assert 1 <= kept < 6 and len(table) == kept
    from evservo.runs.grid import load_grid

    resumed = run_sweep(load_grid(grid_file), out, client=client, progress=False, echo=lambda _: None)
    assert (resumed.cached, resumed.ran, resumed.failed) == (kept, 6 - kept, 0)


def test_dask_scratch_left_by_a_killed_sweep_is_removed_by_the_next_one(tmp_path):
    """A SIGKILLed sweep leaves its workers' scratch folders in TMPDIR; the next local sweep removes
    them (Dask's WorkSpace purges every folder whose lock no live process holds) and leaves its own
    behind no more."""
    scratch = tmp_path / "tmp" / "dask-scratch-space"
    for name in ("worker-killed01", "scheduler-killed02"):
        (scratch / name / "storage").mkdir(parents=True)
        (scratch / name / "storage" / "spill.bin").write_bytes(bytes(1024))
        (scratch / f"{name}.dirlock").write_text("")  # the lock file of a process that is gone
    grid_file = tmp_path / "grid.toml"
    grid_file.write_text('scenario = "sudden-start"\nduration_s = 0.05\n')
    proc = subprocess.run(
        [sys.executable, "-m", "evservo.cli", "sweep", str(grid_file), "--out", str(tmp_path / "o")]
        + ["--workers", "1", "--no-progress"],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "TMPDIR": str(tmp_path / "tmp")},
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    left = sorted(p.name for p in scratch.iterdir() if not p.name.endswith(".lock"))
    assert left == [], left
