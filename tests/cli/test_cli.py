"""The evservo command line: run, compare, errors, and that it leaves viser alone."""

from __future__ import annotations

import json

import numpy as np
import pytest

from evservo.cli import main
from evservo.runs.compare import format_table


@pytest.mark.filterwarnings("error::UserWarning")  # a classical run has no transitions: no empty legend
def test_run_writes_trace_summary_and_plots(tmp_path, capsys):
    out = tmp_path / "r"
    code = main(
        [
            "run",
            "sudden-start",
            "--mode",
            "classical",
            "--duration",
            "0.6",
            "--speed",
            "0.4",
            "--seed",
            "3",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    s = json.loads((out / "summary.json").read_text())
    assert (s["mode"], s["seed"], s["speed_m_s"]) == ("classical", 3, 0.4)
    assert s["sim_time_s"] == 0.6
    for name in ("trace.npz", "error.png", "features.png", "dt_histograms.png"):
        assert (out / name).is_file()
    assert "lost=False" in capsys.readouterr().out


def test_run_a_toml_file(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text('[scenario]\nextends = "arm-still"\nname = "mine"\nduration_s = 0.3\n')
    assert main(["run", str(f), "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["scenario"] == "mine"


def test_bad_input_is_a_clear_error(capsys, tmp_path):
    assert main(["run", "no-such-scenario", "--out", str(tmp_path)]) == 2
    assert "built-in scenarios are" in capsys.readouterr().err
    f = tmp_path / "bad.toml"
    f.write_text('[scenario]\nextends = "sudden-start"\nduration_s = -1\n')
    assert main(["run", str(f), "--out", str(tmp_path)]) == 2
    assert "scenario.duration_s must be > 0" in capsys.readouterr().err


def test_compare_prints_and_saves_the_table(tmp_path, capsys):
    code = main(
        [
            "compare",
            "sudden-start",
            "--speeds",
            "0.2,0.4",
            "--modes",
            "classical",
            "--duration",
            "0.3",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    rows = json.loads((tmp_path / "compare.json").read_text())
    assert [(r["mode"], r["speed_m_s"]) for r in rows] == [("classical", 0.2), ("classical", 0.4)]
    out = capsys.readouterr().out
    assert "classical" in out and "0.40" in out
    assert (tmp_path / "compare.png").is_file() and (tmp_path / "compare.csv").read_text().count("\n") == 3


def test_format_table_lines_up_modes():
    rows = [
        {
            "speed_m_s": 0.2,
            "mode": m,
            "lost": m == "classical",
            "max_error_px": 1.0,
            "rms_error_px": 0.5,
            "response_latency_s": None if m == "auto" else 0.1,
        }
        for m in ("classical", "auto")
    ]
    text = format_table(rows)
    header, _, _, row = text.splitlines()
    assert header.index("auto") < header.index("classical")  # modes in MODES order
    assert row.split("|")[1].split()[0] == "no" and row.split("|")[2].split()[0] == "yes"


def test_run_records_the_simulated_dvs_stream(tmp_path, capsys):
    """--record writes the sensor's whole stream: as many events as the trace counted per step,
    time-sorted, inside the DVS128, and the AEDAT4 and .npz files hold the same stream."""
    from evservo.events import DVS128, validate_events
    from evservo.io import open_events

    streams = {}
    for suffix in (".npz", ".aedat4"):
        out = tmp_path / suffix[1:]
        rec = tmp_path / f"events{suffix}"
        argv = [
            "run",
            "sudden-start",
            "--duration",
            "0.8",
            "--seed",
            "2",
            "--out",
            str(out),
            "--no-plots",
            "--record",
            str(rec),
        ]
        assert main(argv) == 0
        src = open_events(rec)
        assert src.sensor_size == DVS128
        streams[suffix] = validate_events(src.read(), DVS128)
        trace = np.load(out / "trace.npz")
        assert streams[suffix].size == int(trace["n_events"].sum()) > 1000
    assert np.array_equal(streams[".npz"], streams[".aedat4"])


def test_record_with_an_unknown_suffix_fails_before_the_run(tmp_path, capsys):
    assert main(["run", "sudden-start", "--record", str(tmp_path / "events.txt"), "--out", str(tmp_path)]) == 2
    assert "--record" in capsys.readouterr().err and not (tmp_path / "summary.json").exists()


def test_version_prints_the_installed_distributions_version(capsys):
    import importlib.metadata

    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"evservo {importlib.metadata.version('evservo')}"


def test_warmup_reaches_stage_2_with_both_event_sources(capsys):
    """The warm-up must call the kernels a first sudden start would compile late (stage 2's AVF and
    tracker), so each of its runs has to get there."""
    assert main(["warmup"]) == 0
    out = capsys.readouterr().out
    assert "auto/avf: 1.2 s simulated, stages (1, 2)" in out and "events/tracker: 1.2 s simulated, stages (1, 2)" in out


@pytest.mark.parametrize(
    "flags, says",
    [
        (["--stability-segment-s", "5"], "longer than the run"),  # 0.5 + 0.3 + 5 s > the 3 s sudden start
        (["--stability-settle-s", "2.5"], "longer than the run"),
        (["--stability-min-amplitude-px", "0"], "min_amplitude_px must be a finite number > 0"),
        (["--stability-segment-s", "-1"], "segment_s must be a finite number > 0"),
        (["--stability-growth-ratio", "1"], "growth_ratio must be a finite number > 1"),
    ],
)
def test_bad_stability_thresholds_are_refused_before_the_run(capsys, tmp_path, flags, says):
    out = tmp_path / "o"
    assert main(["run", "sudden-start", "--out", str(out), "--no-plots", *flags]) == 2
    err = capsys.readouterr().err
    assert says in err and "evservo run: error" in err
    assert not out.exists()  # nothing ran, nothing was written


def test_reproduce_refuses_an_unknown_stability_rule(capsys, tmp_path):
    assert main(["reproduce", "--out", str(tmp_path / "r"), "--stability-rule", "wobble"]) == 2
    err = capsys.readouterr().err
    assert "oscillation, reversals" in err and "'wobble'" in err
    assert not (tmp_path / "r").exists()
