"""`evservo sweep` and `evservo sweep-plot` on the command line: bad input is exit code 2 with one line
naming the key or the address, before any run starts; plots of a table are PNGs that show something."""

from __future__ import annotations

import socket

import numpy as np
import pytest

from evservo.cli import main
from evservo.runs.store import SweepStore

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _grid(tmp_path, body: str):
    f = tmp_path / "grid.toml"
    f.write_text('scenario = "sudden-start"\nduration_s = 0.2\n' + body)
    return f


def _error_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("evservo sweep: error: ")
    return err


@pytest.mark.parametrize(
    ("body", "names"),
    [
        ('[grid]\nmode = ["events"]\nlamda_per_s = [20.0]\n', "'lamda_per_s'"),
        ("[grid]\nspeed_m_s = []\n", "'speed_m_s' has an empty list"),
        ("[grid]\npipeline.cluster.r_px = [25.0, -3.0]\n", "pipeline.cluster.r_px = -3.0"),
        ('[grid]\nmode = ["auto", "backwards"]\n', "mode = 'backwards'"),
    ],
)
def test_a_bad_grid_is_exit_code_2_with_one_line_and_no_run(tmp_path, capsys, body, names):
    out = tmp_path / "out"
    assert main(["sweep", str(_grid(tmp_path, body)), "--out", str(out), "--workers", "1", "--no-progress"]) == 2
    assert names in _error_line(capsys)
    assert not out.exists()


def test_an_unreachable_scheduler_is_exit_code_2_naming_the_address(tmp_path, capsys):
    with socket.socket() as s:  # a port nobody listens on: bound, then closed
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    out = tmp_path / "out"
    argv = ["sweep", str(_grid(tmp_path, "")), "--out", str(out), "--scheduler", address, "--connect-timeout", "2"]
    assert main(argv) == 2
    err = _error_line(capsys)
    assert f"cannot reach the Dask scheduler at {address}" in err
    assert not any((out / "records").glob("*.json"))


def test_a_malformed_address_and_a_missing_grid_file_are_clear_errors(tmp_path, capsys):
    assert main(["sweep", str(_grid(tmp_path, "")), "--out", str(tmp_path / "o"), "--scheduler", "my laptop"]) == 2
    assert "'my laptop' is not a Dask scheduler address" in _error_line(capsys)
    assert main(["sweep", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "nope.toml does not exist" in _error_line(capsys)
    assert main(["sweep", str(_grid(tmp_path, "")), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert "--workers must be >= 1" in _error_line(capsys)


def _fake_sweep(tmp_path):
    """A results table of a 3 × 2 × 2 grid (speed, tau1, mode) written by the store, with figures
    that depend on the keys, so each plot has something to show."""
    store = SweepStore(tmp_path)
    rows = []
    for v in (0.2, 0.4, 0.6):
        for tau1 in (20_000, 50_000):
            for mode in ("events", "classical"):
                for seed in (0, 1):
                    err = 10 * v + tau1 / 1e4 + (5 if mode == "classical" else 0) + seed
                    rows.append(
                        {
                            "key": f"{v}-{tau1}-{mode}-{seed}",
                            "status": "ok",
                            "speed_m_s": v,
                            "pipeline.classify.tau1_us": tau1,
                            "mode": mode,
                            "seed": seed,
                            "max_error_px": err,
                            "lost": err > 12,
                            "response_latency_s": 0.01 * seed + v / 10,
                        }
                    )
    rows.append({"key": "broken", "status": "failed", "speed_m_s": 0.2, "mode": "events", "seed": 9, "error": "boom"})
    store.write_table(rows)
    store.write_manifest({"keys": ["speed_m_s", "pipeline.classify.tau1_us", "mode"]})
    return rows


def _is_png_with_content(path) -> bool:
    from matplotlib.image import imread

    return path.read_bytes()[:8] == PNG_SIGNATURE and float(np.std(imread(path))) > 0.01


def test_sweep_plot_writes_the_builtin_views_and_a_chosen_one(tmp_path, capsys):
    _fake_sweep(tmp_path)
    assert main(["sweep-plot", str(tmp_path)]) == 0
    written = sorted(p.name for p in (tmp_path / "plots").glob("*.png"))
    assert "lines-max_error_px-over-speed_m_s-by-mode.png" in written
    assert "heatmap-lost.png" in written and len(written) == 9  # 3 figures × (2 keys + 1 heatmap)
    assert all(_is_png_with_content(tmp_path / "plots" / n) for n in written)
    one = tmp_path / "one.png"
    argv = [
        "sweep-plot",
        str(tmp_path),
        "--x",
        "speed_m_s",
        "--y",
        "max_error_px",
        "--color",
        "mode",
        "--out",
        str(one),
    ]
    assert main(argv) == 0 and _is_png_with_content(one)
    heat = tmp_path / "heat.png"
    argv = [
        "sweep-plot",
        str(tmp_path),
        "--view",
        "heatmap",
        "--x",
        "speed_m_s",
        "--y",
        "pipeline.classify.tau1_us",
        "--value",
        "max_error_px",
        "--out",
        str(heat),
    ]
    assert main(argv) == 0 and _is_png_with_content(heat)


def test_a_heatmap_cell_is_the_mean_over_the_other_keys_and_the_seeds(tmp_path):
    from evservo.runs.sweep_plots import heatmap_cells

    rows = [r for r in _fake_sweep(tmp_path) if r["status"] == "ok"]
    xs, ys, cells = heatmap_cells(rows, "speed_m_s", "mode", "max_error_px")
    assert xs == [0.2, 0.4, 0.6] and ys == ["events", "classical"]
    # max_error_px = 10 v + τ1/10⁴ + 5 (classical) + seed; mean over τ1 ∈ {2, 5} and seed ∈ {0, 1}: 10 v + 3.5 + 0.5
    want = [[10 * v + 4.0 + (5 if m == "classical" else 0) for v in xs] for m in ys]
    assert np.allclose(cells, want)
    _, _, lost = heatmap_cells(rows, "speed_m_s", "mode", "lost")
    assert 0.0 <= lost.min() < lost.max() <= 1.0  # a boolean figure is a share of runs


def test_sweep_plot_names_an_unknown_column(tmp_path, capsys):
    _fake_sweep(tmp_path)
    assert main(["sweep-plot", str(tmp_path), "--x", "speed", "--y", "max_error_px"]) == 2
    err = capsys.readouterr().err
    assert "'speed' is not a column" in err and "speed_m_s" in err
    assert main(["sweep-plot", str(tmp_path / "nothing")]) == 2
    assert "results.parquet does not exist" in capsys.readouterr().err


def test_compare_takes_every_run_option_as_evservo_run_does(tmp_path, capsys):
    """compare is a sweep over a base built by the same overrides as `evservo run`: an option it does
    not name itself (the frame camera's delay) reaches every run."""
    import pyarrow.parquet as pq

    argv = [
        "compare",
        "sudden-start",
        "--speeds",
        "0.3",
        "--modes",
        "classical,events",
        "--duration",
        "0.2",
        "--frame-delay-ms",
        "30",
        "--seed",
        "4",
        "--out",
        str(tmp_path),
    ]
    assert main(argv) == 0
    rows = pq.read_table(tmp_path / "results.parquet").to_pylist()
    assert [(r["mode"], r["seed"], r["frame_delay_ms"]) for r in rows] == [("classical", 4, 30.0), ("events", 4, 30.0)]
    assert main(argv) == 0  # the second time from the cache
    assert "2 cached in" in capsys.readouterr().out
