"""A sweep on a Dask cluster of separate processes (``dask scheduler`` and two ``dask worker`` on
127.0.0.1), as a SLURM allocation would give: it completes, and it still completes, with every run
present exactly once, when one worker is killed in the middle of it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

pytestmark = pytest.mark.slow

DASK = str(Path(sys.executable).parent / "dask")
N_RUNS = 8


def _wait(predicate, timeout_s: float, what: str, procs=()):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        for p in procs:
            assert p.poll() is None, f"{what}: a process ended early ({p.args[:3]}): {p.stderr.read()[-2000:]}"
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two workers (no nanny: killing the process kills the worker); yields
    (address, {name: worker process}, {name: worker address}); every process is ended afterwards."""
    sched_file = tmp_path / "scheduler.json"
    common = ["--dashboard-address", "127.0.0.1:0"]
    procs = [
        subprocess.Popen(
            [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--scheduler-file", str(sched_file), *common],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
    ]
    try:
        _wait(lambda: sched_file.is_file() and sched_file.stat().st_size > 0, 60, "the scheduler", procs)
        address = json.loads(sched_file.read_text())["address"]
        workers = {}
        for name in ("w1", "w2"):
            workers[name] = subprocess.Popen(
                [
                    DASK,
                    "worker",
                    address,
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--host",
                    "127.0.0.1",
                    "--name",
                    name,
                    *common,
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
            )
            procs.append(workers[name])
        from distributed import Client

        with Client(address, timeout=30) as c:
            c.wait_for_workers(2, timeout=60)
            names = {info["name"]: addr for addr, info in c.scheduler_info()["workers"].items()}
        yield address, workers, names
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=30)


def test_a_sweep_on_a_separate_cluster_survives_a_killed_worker(tmp_path, cluster):
    address, workers, names = cluster
    grid = tmp_path / "grid.toml"
    seeds = ", ".join(str(s) for s in range(N_RUNS // 2))
    grid.write_text(
        f'scenario = "sudden-start"\nduration_s = 0.7\nseeds = [{seeds}]\n[grid]\nmode = ["events", "classical"]\n'
    )
    out = tmp_path / "out"
    sweep = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "evservo.cli",
            "sweep",
            str(grid),
            "--out",
            str(out),
            "--scheduler",
            address,
            "--no-progress",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        records = out / "records"
        _wait(lambda: records.is_dir() and any(records.glob("*.json")), 180, "the first finished run", [sweep])
        os.kill(workers["w1"].pid, signal.SIGKILL)
        killed_at = time.time()
        done_before = len(list(records.glob("*.json")))
        stdout, stderr = sweep.communicate(timeout=300)
    finally:
        if sweep.poll() is None:
            sweep.kill()
    assert workers["w1"].wait(timeout=30) == -signal.SIGKILL
    assert sweep.returncode == 0, stderr[-3000:]
    assert done_before < N_RUNS, "the worker was killed after the sweep had finished: the test proves nothing"
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert len(rows) == N_RUNS and len({r["key"] for r in rows}) == N_RUNS
    assert sorted((r["mode"], r["seed"]) for r in rows) == sorted(
        (m, s) for m in ("events", "classical") for s in range(N_RUNS // 2)
    )
    assert all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]
    assert f"{N_RUNS} finished, 0 cached, 0 failed" in stdout
    later = [json.loads(p.read_text()) for p in records.glob("*.json") if p.stat().st_mtime > killed_at + 0.5]
    assert later, "no run finished after the kill"
    assert {r["worker"] for r in later} == {names["w2"]}  # the survivor ran what was left, the lost task too
