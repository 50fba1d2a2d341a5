"""``evservo reproduce --quick``: the report's structure, and that its numbers come from the runs.

One quick run (short versions of every experiment: 82 runs, 117 s alone on two cores at 79103ce,
3–4 minutes beside the suite's other worker) is shared by the tests. They check that every section
is there, that every image the index references exists and is a PNG that decodes, that every number
in a table can be found in ``results.json``, and that figures of ``results.json`` can be computed
again, independently, from the saved traces and the recording itself (so none of them is a constant).
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from evservo.cli import main

pytestmark = pytest.mark.slow

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
NUMBER = r"-?\d[\d,]*(?:\.\d+)?"
NUMERIC_CELL = re.compile(rf"^{NUMBER}(?:, {NUMBER})*$")
SECTION_HEADINGS = (
    "## 1. Figures 4–5",
    "## 2. Figure 8",
    "## 3. Figure 10",
    "## 4. The sudden start",
    "## 5. When events win",
    "## 6. The real recording",
    "## 7. Benchmarks",
    "## Targets",
    "## Where our system disagrees",
)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    argv = ["reproduce", "--quick", "--out", str(out), "--jobs", "2", "--no-progress"]
    assert main([*argv, "--dashboard-address", "127.0.0.1:0"]) == 0  # the default, given: it reaches the cluster
    return out, (out / "index.md").read_text(encoding="utf-8"), json.loads((out / "results.json").read_text())


def _tables(md: str) -> list[list[list[str]]]:
    """Every markdown table's body rows (header and rule left out), as lists of stripped cells."""
    tables, rows, in_table = [], [], False
    for line in md.splitlines() + [""]:
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not in_table:
                in_table, rows = True, []
                continue  # the header row
            if set("".join(cells)) <= set("-: "):
                continue  # the rule under the header
            rows.append(cells)
        elif in_table:
            tables.append(rows)
            in_table = False
    return tables


def _leaves(obj):
    if isinstance(obj, dict):
        for v in obj.values():
            yield from _leaves(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _leaves(v)
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        yield obj


def test_every_section_and_the_targets_are_present(report):
    _, md, res = report
    for heading in SECTION_HEADINGS:
        assert heading in md, heading
    positions = [md.index(h) for h in SECTION_HEADINGS]
    assert positions == sorted(positions), "sections out of order"
    for key in (
        "figs45",
        "fig8",
        "fig10",
        "sudden_start",
        "crossover",
        "real_recording",
        "benchmarks",
        "targets",
        "meta",
    ):
        assert key in res, key
    assert res["meta"]["quick"] is True and "--quick" in res["meta"]["command"]
    for t in res["targets"]:
        assert t["met"] == (t["measured"] is not None and t["measured"] >= t["required"]), t
        assert t["why"], t


def test_every_referenced_image_exists_and_is_a_png_with_a_caption_and_command(report):
    out, md, _ = report
    refs = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert len(refs) >= 10
    from matplotlib.image import imread

    lines = md.splitlines()
    for ref in refs:
        path = out / ref
        assert path.is_file(), ref
        assert path.read_bytes()[:8] == PNG_SIGNATURE, ref
        img = imread(path)
        assert img.ndim == 3 and img.shape[0] >= 100 and img.shape[1] >= 100, (ref, img.shape)
        assert img.std() > 0.01, f"{ref} is blank"
        i = next(k for k, line in enumerate(lines) if f"]({ref})" in line)
        caption = next(line for line in lines[i + 1 :] if line.strip())
        assert caption.startswith("*Figure") and "Command: `evservo" in caption, (ref, caption)
    written = {str(p.relative_to(out)) for p in out.rglob("*.png")}
    assert written == set(refs), f"PNGs not referenced by the index: {written - set(refs)}"


def test_every_number_in_the_tables_is_in_results_json(report):
    _, md, res = report
    formatted = set()
    for v in _leaves(res):
        for d in range(4):
            formatted.add(f"{float(v):.{d}f}")
    checked = 0
    missing = []
    for rows in _tables(md):
        for row in rows:
            for c in row:
                if not NUMERIC_CELL.match(c):
                    continue
                for number in c.split(", "):
                    checked += 1
                    if number.replace(",", "") not in formatted:
                        missing.append((row[0], c))
    assert checked > 200, f"only {checked} numbers in the tables"
    assert not missing, f"numbers in tables not found in results.json: {missing[:10]}"


def _latency_s(time_s, camera_xy, onset_s, threshold_m=0.002):
    """Onset → the first step whose camera is ``threshold_m`` from its position at the onset (a plain loop)."""
    start = None
    for t, xy in zip(time_s, camera_xy):
        if t < onset_s - 1e-9:
            continue
        if start is None:
            start = xy
        if np.hypot(*(xy - start)) >= threshold_m:
            return t - onset_s
    return None


def test_sudden_start_summaries_and_envelopes_are_recomputed_from_the_traces(report):
    out, _, res = report
    ss = res["sudden_start"]
    runs = ss["runs"]
    assert len(runs) >= 10
    for r in runs:
        tr = np.load(out / r["trace_file"])
        err = tr["error_px"]
        assert r["lost"] == bool(tr["lost"].any())
        assert r["max_error_px"] == pytest.approx(float(np.max(err)), rel=1e-9)
        assert r["rms_error_px"] == pytest.approx(float(np.sqrt(np.mean(err**2))), rel=1e-9)
        lat = _latency_s(tr["time_s"], tr["camera_xy_m"], r["motion_onset_s"])
        assert (r["response_latency_s"] is None) == (lat is None)
        if lat is not None:
            assert r["response_latency_s"] == pytest.approx(lat, abs=1e-9)
            assert r["response_latency_ms"] == pytest.approx(1000 * lat, abs=1e-6)
        switches = tr["time_s"][1:][tr["stage"][1:] != tr["stage"][:-1]]
        assert r["stage_switch_times_s"] == pytest.approx(list(switches))
    by = {}
    for r in runs:
        by.setdefault(
            (r["mode"], r["accel_m_s2"], r["lambda_per_s"], r["lambda_classical_per_s"], r["feedforward"]), []
        ).append(r)
    for e in ss["envelopes"]:
        series = sorted(
            by[(e["mode"], e["accel_m_s2"], e["lambda_per_s"], e["lambda_classical_per_s"], e["feedforward"])],
            key=lambda r: r["speed_m_s"],
        )
        first_lost = next((r["speed_m_s"] for r in series if r["lost"]), None)
        tracked = [r["speed_m_s"] for r in series if first_lost is None or r["speed_m_s"] < first_lost]
        assert e["first_lost_m_s"] == first_lost
        assert e["fastest_tracked_m_s"] == (max(tracked) if tracked else None)
    # the gains of the grid are the sweep's: the highest stable grid value with a stable lower neighbour
    for mode, rows in ss["sweep"].items():
        key = "lambda_classical_per_s" if mode == "classical" else "lambda_per_s"
        if ss["stability_rule"] == "reversals":
            stable = sorted((r[key], (not r["lost"]) and r["camera_reversals"] <= ss["max_reversals"]) for r in rows)
        else:
            stable = sorted((r[key], (not r["lost"]) and r["oscillating"] is False) for r in rows)
        ok = [lam for i, (lam, good) in enumerate(stable) if good and (i == 0 or stable[i - 1][1])]
        assert ss["gains"][mode] == (max(ok) if ok else min(ss["sweep_grid_per_s"]))
        assert [r["stable"] for r in rows] == [good for _, good in stable]


def test_the_maps_arm_bound_and_hybrids_are_recomputed_from_the_traces(report):
    """The arm's bound (issue 18, item 5): the highest camera speed held over 20 ms in any run of the map,
    recomputed with a plain loop over the saved traces; the hybrids run their parts' picked gains."""
    out, _, res = report
    cx = res["crossover"]
    best = 0.0
    for r in cx["runs"]:
        tr = np.load(out / r["trace_file"])
        t, xy = tr["time_s"], tr["camera_xy_m"]
        j = 0
        for i in range(len(t)):
            while j < len(t) and t[j] < t[i] + 0.02 - 1e-9:
                j += 1
            if j == len(t):
                break
            best = max(best, float(np.hypot(*(xy[j] - xy[i]))) / (t[j] - t[i]))
    assert cx["arm_bound_m_s"] == pytest.approx(best, rel=1e-9)
    for c in cx["cells"]:
        assert c["above_arm_bound"] == (c["speed_m_s"] > best)
    for name, (lam, lam_c) in cx["hybrid_gains"].items():
        source_top = name.removeprefix("hybrid-")
        assert lam == cx["gains"][source_top]
        runs = [r for r in cx["runs"] if r["config"] == name]
        assert runs and all(r["gain_per_s"] == lam and r["gain_classical_per_s"] == lam_c for r in runs)


def test_figs45_window_statistics_are_recomputed_from_the_trace(report):
    out, _, res = report
    f = res["figs45"]
    tr = np.load(out / f["trace_file"])
    assert len(f["robots"]) == 2
    for r in f["robots"]:
        k = r["robot"]
        counts = tr[f"robot{k}_cluster_transitions"][tr[f"robot{k}_active"]]
        assert r["active_windows"] == counts.size > 5
        assert r["cluster_transitions_mean"] == pytest.approx(counts.mean())
        assert r["cluster_transitions_std"] == pytest.approx(counts.std())
        err = np.hypot(*(tr[f"robot{k}_cluster_px"] - tr[f"robot{k}_true_px"]).T)[tr[f"robot{k}_active"]]
        assert r["centre_error_mean_px"] == pytest.approx(np.nanmean(err))
    fast, slow = sorted(f["robots"], key=lambda r: -r["speed_m_s"])
    assert (fast["class_name"], slow["class_name"]) == ("fast", "band")  # the speed classes separate the robots
    assert fast["purity_percent"] > 90 and slow["purity_percent"] > 90


def test_fig8_phase_measures_are_recomputed_from_the_histograms(report):
    out, _, res = report
    f = res["fig8"]
    tr = np.load(out / f["trace_file"])
    assert [p["phase"] for p in f["phases"]] == ["a", "b", "c"]
    for p in f["phases"]:
        counts = tr["counts"][p["step"]]
        n = int(counts.sum())
        assert p["n_in_range"] == n
        assert p["flatness_measure"] == pytest.approx(counts.max() * counts.size / n)
        flat = n < f["min_count"] or counts.max() * counts.size < f["peak_ratio"] * n
        assert p["flat"] == flat == bool(tr["flat"][p["step"]])
        assert p["time_s"] == pytest.approx(float(tr["time_s"][p["step"]]))


def test_fig10_avf_figures_are_recomputed_from_the_trace(report):
    out, _, res = report
    f = res["fig10"]
    tr = np.load(out / f["trace_file"])
    ok = tr["inside"] & (tr["moved_m"] >= 0.09) & tr["valid"]
    centre = tr["avf_px"][:, :2].mean(axis=1)
    err = np.hypot(*(centre - tr["true_px"]).T)[ok]
    assert f["packets_valid"] == int(ok.sum()) > 20
    assert f["centre_error_mean_px"] == pytest.approx(err.mean())
    axis = np.hypot(*(tr["avf_px"][:, 0] - tr["avf_px"][:, 1]).T)[ok]
    assert f["axis_length_mean_px"] == pytest.approx(axis.mean())


def test_real_recording_counts_match_the_file(report, short_recording):
    out, _, res = report
    rr = res["real_recording"]
    assert not rr["skipped"]
    rec = next(r for r in rr["recordings"] if r["name"] == short_recording.name)
    # independent of evservo's reader: AEDAT 2.0 = '#' header lines, then 8-byte big-endian records
    data = short_recording.read_bytes()
    pos = 0
    while data.startswith(b"#", pos):
        pos = data.index(b"\n", pos) + 1
    assert rec["events_read"] == (len(data) - pos) // 8
    summary = json.loads((out / rec["summary_file"]).read_text())
    assert rec["events_kept"] == summary["events_kept"]
    assert rec["windows_with_avf"] == sum(1 for w in summary["windows"] if w["avf_packets"] > 0) > 0


def test_benchmark_figures_are_consistent(report):
    _, _, res = report
    b = res["benchmarks"]
    for s in b["pipeline"]["streams"]:
        w = s["whole"]
        assert w["meps_cpu"] == pytest.approx(w["events"] / w["cpu_s"] / 1e6)
        for c in s["comparisons"]:
            chain, filt, ref = c["rows"]
            assert c["chain_over_reference"] == pytest.approx(ref["cpu_s"] / chain["cpu_s"])
            assert filt["kept"] <= filt["events"] and ref["kept"] <= ref["events"]
    mem = b["memory"]["runs"]
    assert all(m["peak_rss_mib"] > 50 for m in mem)
    assert all(m["rtf"] > 0 for m in b["loop"]["modes"])


def test_bad_options_are_clear_errors(tmp_path, capsys):
    assert main(["reproduce", "--jobs", "0", "--out", str(tmp_path / "r")]) == 2
    assert "--jobs must be >= 1" in capsys.readouterr().err
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["reproduce", "--out", str(f)]) == 2
    assert "is not a directory" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["reproduce", "--only", "fig99"])
    assert "--only takes a comma-separated subset" in capsys.readouterr().err
    assert main(["reproduce", "--out", str(tmp_path / "r"), "--dashboard-address", "nonsense"]) == 2
    assert "--dashboard-address 'nonsense' is not HOST:PORT" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()  # refused before anything ran or was written
