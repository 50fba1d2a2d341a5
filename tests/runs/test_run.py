"""Headless runs: the latency and oscillation measures on analytic traces, determinism, outputs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from evservo.loop import builtin
from evservo.runs.run import response_latency_s, run_scenario, velocity_reversals, write_outputs

pytestmark = pytest.mark.slow  # closed-loop runs of simulated seconds

WALL_KEYS = {"wall_time_s", "rtf", "rtf_steps_only", "timing_s", "wall_in_steps_s"}


def test_response_latency_on_an_analytic_trace():
    t = np.arange(0, 2, 0.004)
    x = np.where(t > 0.7, 0.1 * (t - 0.7), 0.0)  # the camera starts at 0.7 s, 0.1 m/s
    xy = np.column_stack((x, np.zeros_like(x)))
    lat = response_latency_s(t, xy, onset_s=0.5, threshold_m=0.002)
    assert lat == pytest.approx(0.2 + 0.002 / 0.1, abs=0.004)
    assert response_latency_s(t, xy, onset_s=None) is None
    assert response_latency_s(t, np.zeros_like(xy), onset_s=0.5) is None


def test_velocity_reversals_count_turns():
    t = np.linspace(0, 2, 2001)
    line = np.column_stack((0.3 * t, np.zeros_like(t)))
    assert velocity_reversals(t, line) == 0
    wobble = np.column_stack((0.3 * t + 0.05 * np.sin(2 * np.pi * 3 * t), np.zeros_like(t)))  # v < 0 twice a period
    assert velocity_reversals(t, wobble) == 12


@pytest.fixture(scope="module")
def two_runs():
    sc = builtin("sudden-start")
    return run_scenario(sc, duration_s=1.2), run_scenario(sc, duration_s=1.2)


def test_same_scenario_and_seed_give_identical_results(two_runs):
    a, b = two_runs
    assert {k: v for k, v in a.summary.items() if k not in WALL_KEYS} == {
        k: v for k, v in b.summary.items() if k not in WALL_KEYS
    }
    for key, arr in a.trace.arrays.items():
        assert np.array_equal(arr, b.trace[key], equal_nan=arr.dtype.kind == "f"), key


def test_another_seed_changes_the_noise_only_slightly():
    sc = builtin("sudden-start").with_overrides(seed=7)
    c = run_scenario(sc, duration_s=0.4)  # before any motion: only noise events
    base = run_scenario(builtin("sudden-start"), duration_s=0.4)
    assert not np.array_equal(c.trace["n_events"], base.trace["n_events"])
    assert c.summary["seed"] == 7


def test_summary_of_a_sudden_start(two_runs):
    s = two_runs[0].summary
    for key in (
        "lost",
        "rms_error_px",
        "max_error_px",
        "response_latency_s",
        "stage_switch_times_s",
        "sim_time_s",
        "wall_time_s",
        "seed",
        "mode",
    ):
        assert key in s
    assert s["mode"] == "auto" and s["seed"] == 0 and s["sim_time_s"] == pytest.approx(1.2)
    assert not s["lost"]
    assert s["stage_switches"][0]["to"] == 2 and "AVF valid" in s["stage_switches"][0]["reason"]
    assert s["motion_onset_s"] == pytest.approx(0.5)
    assert s["max_axis_tilt_deg"] < 1.0


def test_outputs_are_written(two_runs, tmp_path):
    paths = write_outputs(two_runs[0], tmp_path)
    names = {p.name for p in paths}
    assert names == {"trace.npz", "summary.json", "error.png", "features.png", "dt_histograms.png"}
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["rms_error_px"] == pytest.approx(two_runs[0].summary["rms_error_px"])
    with np.load(tmp_path / "trace.npz") as tr:
        for key in ("time_s", "stage", "s_px", "s_d_px", "error_px", "q", "object_pose", "class_counts"):
            assert key in tr.files
        assert tr["q"].shape == (150, 7) and tr["s_px"].shape == (150, 4, 2)  # 1.2 s at 125 Hz
    for p in paths:
        if p.suffix == ".png":
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
