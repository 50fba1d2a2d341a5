"""``--config FILE.toml`` of ``evservo run``, ``replay`` and ``live``: the same scenario file, flags overriding it.

The file is written by the project's writer (what the app exports); what each command then uses is
checked against the scenario the file was written from, and against the flags where they override it.
"""

from __future__ import annotations

import json
import struct
from dataclasses import asdict

import pytest

from evservo.cli import main
from evservo.cli.main import build_parser
from evservo.cli.replay import pipeline_config_from_args
from evservo.loop import builtin
from evservo.loop.overrides import override_scenario
from evservo.loop.scenario_dump import scenario_to_toml
from evservo.pipeline import TrackerConfig


def _changed():
    """The sudden start with pipeline, tracker and source changed from their defaults."""
    return override_scenario(
        builtin("sudden-start"),
        {
            "pipeline.classify.tau1_us": 7_000,
            "pipeline.classify.tau2_us": 90_000,
            "pipeline.cluster.eps_us": 12_000,
            "pipeline.cluster.r_px": 9.5,
            "pipeline.filter.correlation_time_us": 3_500,
            "pipeline.feature.window_us": 40_000,
            "pipeline.tracker": TrackerConfig(position_tau_us=40_000, support_threshold=7.0),
            "source": "tracker",
            "lambda_per_s": 3.0,
            "duration_s": 0.3,
        },
    )


@pytest.fixture
def config(tmp_path):
    sc = _changed()
    path = tmp_path / "exported.toml"
    path.write_text(scenario_to_toml(sc), encoding="utf-8")
    return sc, path


@pytest.mark.parametrize(
    "command", [["replay", "rec.aedat"], ["live", "--stream", "127.0.0.1:7777", "--duration", "1"]], ids=str
)
def test_replay_and_live_take_the_files_pipeline_and_tracker(config, command):
    sc, path = config
    args = build_parser().parse_args([*command, "--config", str(path)])
    assert pipeline_config_from_args(args) == sc.settings.pipeline  # tracker included: the file's source is it


def test_flags_override_the_file(config):
    sc, path = config
    argv = ["replay", "rec.aedat", "--config", str(path), "--tau1", "5000", "--r", "4", "--source", "avf"]
    cfg = pipeline_config_from_args(build_parser().parse_args(argv))
    assert (cfg.classify.tau1_us, cfg.classify.tau2_us) == (5000, 90_000)  # τ2 still the file's
    assert (cfg.cluster.r_px, cfg.cluster.eps_us) == (4.0, 12_000)
    assert cfg.tracker is None  # --source avf: the tracker does not run
    assert cfg.filter == sc.settings.pipeline.filter and cfg.feature == sc.settings.pipeline.feature


def test_without_config_the_defaults_hold(config):
    from evservo.pipeline import PipelineConfig

    assert pipeline_config_from_args(build_parser().parse_args(["replay", "rec.aedat"])) == PipelineConfig()
    cfg = pipeline_config_from_args(build_parser().parse_args(["replay", "rec.aedat", "--source", "tracker"]))
    assert cfg.tracker == TrackerConfig()


def _aedat2(path):
    head = b"#!AER-DAT2.0\r\n# AEChip: ch.unizh.ini.jaer.chip.retina.DVS128\r\n"
    # DVS128 address: x in bits 1-7, y in bits 8-14, polarity bit 0; a bar sweeping across row 40
    records = [((40 << 8) | ((x % 128) << 1) | (i % 2), 1000 * i) for i, x in enumerate(range(0, 600))]
    path.write_bytes(head + b"".join(struct.pack(">II", a, t) for a, t in records))
    return path


def test_replay_runs_with_the_files_pipeline(config, tmp_path):
    sc, path = config
    rec = _aedat2(tmp_path / "bar.aedat")
    out = tmp_path / "r"
    assert main(["replay", str(rec), "--config", str(path), "--no-plots", "--no-progress", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    want = asdict(sc.settings.pipeline)
    for part in ("filter", "classify", "cluster", "feature", "tracker"):
        assert s["pipeline_config"][part] == want[part], part
    assert s["tracker_run"] is True


def test_run_takes_the_file_as_its_scenario(config, tmp_path):
    sc, path = config
    out = tmp_path / "o"
    assert main(["run", "--config", str(path), "--no-plots", "--out", str(out), "--mode", "events"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert (s["scenario"], s["mode"], s["sim_time_s"]) == (sc.name, "events", 0.3)  # the flag overrides the file


def test_config_errors_are_one_clear_line(config, tmp_path, capsys):
    _, path = config
    assert main(["run", "sudden-start", "--config", str(path), "--out", str(tmp_path / "x")]) == 2
    assert "give the scenario once" in capsys.readouterr().err
    assert main(["run", "--out", str(tmp_path / "x")]) == 2
    assert "--config FILE.toml" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text('[scenario]\nextends = "sudden-start"\n[scenario.pipeline.cluster]\nrr_px = 3\n')
    assert main(["replay", str(tmp_path / "x.aedat"), "--config", str(bad), "--out", str(tmp_path / "y")]) == 2
    err = capsys.readouterr().err
    assert (
        "scenario.pipeline.cluster.rr_px is not a known key; did you mean scenario.pipeline.cluster.r_px" in err
        and err.count("\n") == 1
    )
    assert main(["replay", str(tmp_path / "x.aedat"), "--config", str(tmp_path / "a.json")]) == 2
    assert "ending in .toml" in capsys.readouterr().err
