"""``evservo reproduce`` on the sweep engine: a second report over the same folder reuses every run, a
changed parameter reruns only the runs it changes, and the reused runs give the same numbers.

A tiny sudden-start section (one speed, two gains in the λ sweep, 0.7 simulated s: the robot sets off
at 0.5 s) stands for the report; the other sections plan their runs the same way.
"""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from evservo.reproduce import orchestrate
from evservo.reproduce.params import QUICK
from evservo.runs.sweep import TIMING_KEYS

pytestmark = pytest.mark.slow

TINY = replace(
    QUICK.sudden_start,
    speeds_m_s=(0.4,),
    accels_m_s2=(5.0,),
    duration_s=0.7,
    sweep_lambdas_per_s=(8.0, 60.0),
    sweep_speed_m_s=0.4,
    stability_rule="reversals",  # 0.7 s ends before the oscillation rule's settle time and segment
)


def _report(out, monkeypatch, section):
    monkeypatch.setattr(orchestrate, "params_for", lambda quick: replace(QUICK, sudden_start=section))
    return orchestrate.reproduce(out, quick=True, jobs=2, only=("sudden_start",), progress=False)


def _untimed(obj):
    """``obj`` without the figures that measure wall-clock time (they differ between any two runs)."""
    if isinstance(obj, dict):
        return {k: _untimed(v) for k, v in obj.items() if k not in TIMING_KEYS}
    if isinstance(obj, list):
        return [_untimed(v) for v in obj]
    return obj


def _no_cluster(*args, **kwargs):
    raise AssertionError("a Dask cluster was opened although every run was in the store")


def test_a_second_report_reuses_every_run_and_a_changed_speed_runs_only_its_runs(tmp_path, monkeypatch):
    out = tmp_path / "report"
    first = _report(out, monkeypatch, TINY)
    runs = first["meta"]["runs"]
    assert runs["ran"] == runs["runs"] >= 8 and runs["reused"] == 0
    assert runs["store"] == str(out / "runs")
    assert len(list((out / "runs" / "records").glob("*.json"))) == runs["runs"]
    assert (out / "runs" / "results.parquet").is_file()
    saved = json.loads((out / "results.json").read_text())["sudden_start"]

    monkeypatch.setattr("evservo.runs.plans.dask_client", _no_cluster)
    second = _report(out, monkeypatch, TINY)
    assert second["meta"]["runs"] == {**runs, "reused": runs["runs"], "ran": 0}
    again = json.loads((out / "results.json").read_text())["sudden_start"]
    assert _untimed(again) == _untimed(saved)  # the same runs, the same numbers, the same figures' data
    assert again["runs"][0]["wall_time_s"] == saved["runs"][0]["wall_time_s"]  # taken from the store, not rerun

    monkeypatch.undo()
    third = _report(out, monkeypatch, replace(TINY, speeds_m_s=(0.4, 0.6)))
    new = {r["key"] for r in third["sudden_start"]["runs"] if r["speed_m_s"] == 0.6}
    assert third["meta"]["runs"]["ran"] == len(new) >= 5
    assert third["meta"]["runs"]["reused"] == runs["runs"]
    old = {r["key"] for r in saved["runs"]}
    assert {r["key"] for r in third["sudden_start"]["runs"]} == old | new
