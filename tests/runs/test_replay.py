"""``evservo replay``: the pipeline over the real DVS128 recording, summary counts, PNGs, bad input.

The recording (``../shared/data/dvs128/DVS128-2017-03-21-short.aedat``, 6.18 s) shows a
hand-held bar swept twice across the view (right to left from about 1.9 s, left to right from
about 3.7 s), plus some activity at the top edge (rows 0–9) at the very start and after 5.6 s,
and the sensor's background noise.

Band of interest, chosen from the recording's own Δt histogram (transitions of the events that
the background-activity filter keeps at 2 ms, ten log bins per decade): it has one dominant
lobe with its peak at 12.6–20 ms, falling to about 2 % of the peak at 5 ms and at 60 ms; a
second lobe at 1–3 s, which is the same pixels crossed again by the return sweep; and a sparse
tail below 3 ms (noise flicker). Δt there is the time a few-pixel feature of the bar, moving at
about 150 px/s (x from 125 to 10 px in 0.75 s in the tracks), needs to cross a pixel. So
τ1 = 5 ms and τ2 = 60 ms: the band holds the whole lobe (about 98 % of the transitions with
Δt < 0.5 s) and neither the return-sweep lobe nor the flicker. ``test_band_brackets_the_dominant_dt``
checks this against the data.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image
from recording_windows import WINDOW_US, judge_windows

from evservo.cli import main as cli_main
from evservo.events import DVS128, EVENT_DTYPE, packets_by_time
from evservo.io import read_aedat2, write_events
from evservo.pipeline import ClassifyConfig, TransitionDetector, class_counts, classify
from evservo.pipeline.filters import background_activity_filter
from evservo.runs.replay import DT_EDGES_US, iter_packets

TAU1_US, TAU2_US = 5_000, 60_000
CORRELATION_US = 2_000  # FilterConfig's default correlation time of the background-activity filter
PNGS = ("event_windows.png", "dt_histogram.png", "cluster_tracks.png")


@pytest.fixture(scope="module")
def cli_replay(tmp_path_factory):
    """Run ``evservo replay`` in-process once per (file, options); returns the output directory."""
    cache = {}

    def run(path, *extra):
        key = (str(path), extra)
        if key not in cache:
            out = tmp_path_factory.mktemp("replay")
            argv = [
                "replay",
                str(path),
                "--tau1",
                str(TAU1_US),
                "--tau2",
                str(TAU2_US),
                "--window-us",
                str(WINDOW_US),
                "--out",
                str(out),
                "--no-progress",
                *extra,
            ]
            assert cli_main(argv) == 0
            cache[key] = out
        return cache[key]

    return run


def _summary(out) -> dict:
    return json.loads((out / "summary.json").read_text())


def _central_box(events: np.ndarray, lo: float = 5, hi: float = 95):
    """The 5th–95th percentile box of the raw events' x and y (px)."""
    return (np.percentile(events["x"], [lo, hi]), np.percentile(events["y"], [lo, hi]))


def test_judged_windows_are_the_documented_ones(short_recording):
    moving, quiet = judge_windows(read_aedat2(short_recording))
    assert moving.tolist() == list(range(19, 26)) + list(range(37, 45))
    assert quiet.tolist() == list(range(3, 18)) + list(range(30, 37)) + list(range(48, 56))


def test_pipeline_finds_the_moving_bar_and_nothing_in_quiet_windows(short_recording, cli_replay):
    """Windows judged by :func:`judge_windows` (raw event rate); the pipeline's view per window.

    Moving windows: a live band cluster, a valid AVF, and the AVF centre inside the central
    5–95 % box of that window's raw events (it is on the bar, wherever the bar is). Quiet windows:
    no live band cluster at any packet end and no AVF.
    """
    events = read_aedat2(short_recording)
    moving, quiet = judge_windows(events)
    windows = _summary(cli_replay(short_recording))["windows"]
    k = (events["t"] - events["t"][0]) // WINDOW_US
    for i in moving:
        w = windows[i]
        assert w["clusters_max"]["band"] >= 1, f"window {i}: no band cluster while the bar moves"
        assert w["avf_packets"] > 0 and w["avf"] is not None, f"window {i}: no AVF while the bar moves"
        (x0, x1), (y0, y1) = _central_box(events[k == i])
        cx, cy = w["avf"]["centre_px"]
        assert x0 <= cx <= x1 and y0 <= cy <= y1, f"window {i}: AVF centre {cx:.0f},{cy:.0f} off the bar"
    for i in quiet:
        w = windows[i]
        assert w["clusters_max"]["band"] == 0 and w["avf_packets"] == 0, f"window {i} is quiet: {w}"


def test_the_avf_follows_both_sweeps(short_recording, cli_replay):
    """Across the moving windows of each sweep the AVF centre moves the way the raw events' mean x does."""
    events = read_aedat2(short_recording)
    moving, _ = judge_windows(events)
    windows = _summary(cli_replay(short_recording))["windows"]
    k = (events["t"] - events["t"][0]) // WINDOW_US
    for sweep in (moving[moving < 30], moving[moving > 30]):
        raw_x = np.array([events["x"][k == i].mean() for i in sweep])
        avf_x = np.array([windows[i]["avf"]["centre_px"][0] for i in sweep])
        assert np.corrcoef(raw_x, avf_x)[0, 1] > 0.95
        assert np.sign(avf_x[-1] - avf_x[0]) == np.sign(raw_x[-1] - raw_x[0]) != 0


def test_replay_with_the_tracker_follows_both_sweeps(short_recording, cli_replay):
    """``--source tracker``: in every moving window (judged from the raw rate) a cluster is tracked and the
    window's last tracked centre lies in the central box of that window's raw events; in quiet windows
    nothing is tracked; over each sweep the tracked x follows the raw mean x (measured: one tracked id per
    sweep, 25 of 62 windows tracked, the sweeps and the top-edge activity at the start and after 5.6 s)."""
    events = read_aedat2(short_recording)
    moving, quiet = judge_windows(events)
    out = cli_replay(short_recording, "--source", "tracker")
    s = _summary(out)
    assert s["tracker_run"] and s["pipeline_config"]["tracker"] is not None
    windows = s["windows"]
    k = (events["t"] - events["t"][0]) // WINDOW_US
    boxed = 0
    for i in moving:
        w = windows[i]
        assert w["tracked_packets"] > 0 and w["tracked"] is not None, f"window {i}: nothing tracked while the bar moves"
        (x0, x1), (y0, y1) = _central_box(events[k == i])
        if x0 <= 0 or y0 <= 0 or x1 >= DVS128.width - 1 or y1 >= DVS128.height - 1:
            continue  # the bar enters or leaves: the tracker's centre extrapolates past the edge (tracker.py)
        cx, cy = w["tracked"]["centre_px"]
        assert x0 <= cx <= x1 and y0 <= cy <= y1, f"window {i}: tracked centre {cx:.0f},{cy:.0f} off the bar"
        boxed += 1
    assert boxed >= 10, f"only {boxed} of {len(moving)} moving windows have the bar clear of the edges"
    for i in quiet:
        assert windows[i]["tracked_packets"] == 0, f"window {i} is quiet: {windows[i]['tracked']}"
    for sweep in (moving[moving < 30], moving[moving > 30]):
        raw_x = np.array([events["x"][k == i].mean() for i in sweep])
        track_x = np.array([windows[i]["tracked"]["centre_px"][0] for i in sweep])
        assert np.corrcoef(raw_x, track_x)[0, 1] > 0.95
        assert np.sign(track_x[-1] - track_x[0]) == np.sign(raw_x[-1] - raw_x[0]) != 0
        ids = {windows[i]["tracked"]["tracked_id"] for i in sweep}
        assert len(ids) == 1, f"the tracked id changes within a sweep: {ids}"
    assert s["tracked_packets"] == sum(w["tracked_packets"] for w in windows)
    assert s["windows_with_track"] == sum(1 for w in windows if w["tracked_packets"])
    with Image.open(out / "tracker_track.png") as im:
        pixels = np.asarray(im.convert("RGB"))
    assert pixels.shape[0] > 300 and np.unique(pixels.reshape(-1, 3), axis=0).shape[0] > 10
    plain = _summary(cli_replay(short_recording))
    assert not plain["tracker_run"] and plain["tracked_packets"] == 0
    assert not (cli_replay(short_recording) / "tracker_track.png").exists()
    # the AVF's figures do not depend on whether the tracker ran beside it
    assert [w["avf"] for w in plain["windows"]] == [w["avf"] for w in windows]


def test_band_brackets_the_dominant_dt(short_recording):
    """The reasons for τ1, τ2 in the module docstring hold on the data (transitions computed directly)."""
    kept = background_activity_filter(read_aedat2(short_recording), DVS128, CORRELATION_US)
    dt = TransitionDetector(DVS128).process(kept)["dt"]
    counts, edges = np.histogram(dt, DT_EDGES_US)
    peak = int(np.argmax(counts))
    assert TAU1_US <= edges[peak] and edges[peak + 1] <= TAU2_US
    lobe = dt[dt < 500_000]
    assert np.mean((lobe >= TAU1_US) & (lobe <= TAU2_US)) > 0.95
    second = (dt >= 1_000_000) & (dt <= 3_000_000)
    assert second.sum() > 0.2 * dt.size  # the return-sweep lobe exists and lies above τ2


def test_cli_summary_matches_a_direct_computation(short_recording, cli_replay):
    out = cli_replay(short_recording)
    s = _summary(out)
    events = read_aedat2(short_recording)
    assert s["events_read"] == events.size == 130_114
    kept = background_activity_filter(events, DVS128, CORRELATION_US)
    assert s["events_kept"] == kept.size
    assert sum(w["events_read"] for w in s["windows"]) == s["events_read"]
    assert sum(w["events_kept"] for w in s["windows"]) == s["events_kept"]
    dt = TransitionDetector(DVS128).process(kept)["dt"]
    direct = class_counts(classify(dt, ClassifyConfig(TAU1_US, TAU2_US)))
    assert [s["transitions"][c] for c in ("fast", "band", "slow")] == [int(v) for v in direct]
    assert (
        s["dt_histogram"]["counts"]
        == np.bincount(np.searchsorted(DT_EDGES_US, dt, side="right"), minlength=DT_EDGES_US.size + 1).tolist()
    )
    assert s["n_windows"] == len(s["windows"]) == (int(events["t"][-1] - events["t"][0]) // WINDOW_US) + 1
    assert s["pipeline_config"]["classify"] == {"tau1_us": TAU1_US, "tau2_us": TAU2_US}
    for name in PNGS:
        path = out / name
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        with Image.open(path) as im:
            im.verify()
        with Image.open(path) as im:
            pixels = np.asarray(im.convert("RGB"))
        assert pixels.shape[0] > 200 and pixels.shape[1] > 400
        assert np.unique(pixels.reshape(-1, 3), axis=0).shape[0] > 10  # drawn, not blank
    assert not list(out.glob(".*partial*"))  # atomic writes leave no temporary files


def test_npz_copy_replays_to_the_same_summary(short_recording, cli_replay, tmp_path):
    """The recording written by write_events as .npz replays to the same summary (source and timing aside)."""
    events = read_aedat2(short_recording)
    copy = write_events(tmp_path / "copy.npz", events, DVS128)
    a, b = _summary(cli_replay(short_recording)), _summary(cli_replay(copy, "--no-plots"))
    assert b["source"]["format"] == "npz" and a["source"]["format"] == "aedat2"
    for s in (a, b):
        s.pop("source")
        s.pop("run")
    assert a == b


@given(
    st.lists(st.integers(0, 50), min_size=1, max_size=60), st.lists(st.integers(1, 40), max_size=8), st.integers(1, 30)
)
@settings(max_examples=60, deadline=None)
def test_packets_do_not_depend_on_chunks(gaps, cut_sizes, packet_us):
    """iter_packets over any chunking equals events.packets_by_time over the whole stream."""
    t = 1000 + np.cumsum(gaps)
    events = np.zeros(t.size, EVENT_DTYPE)
    events["t"] = t
    cuts = np.cumsum(cut_sizes)
    chunks = np.split(events, cuts[cuts < t.size])
    got = list(iter_packets(iter(chunks), packet_us))
    expected = list(packets_by_time(events, packet_us))
    assert [k for k, _, _ in got] == list(range(len(got)))
    assert [int(e) for _, _, e in got] == [int(t[0]) + (k + 1) * packet_us for k in range(len(got))]
    assert len(got) == len(expected)
    for (_, p, _), q in zip(got, expected):
        assert np.array_equal(p, q)


def _bad(argv, capsys, out):
    rc = cli_main(["replay", *argv, "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and err.startswith("evservo replay: error: "), err
    assert "Traceback" not in err
    assert not (out / "summary.json").exists()
    return err


def test_bad_input_gives_one_line_and_exit_code_2(short_recording, tmp_path, capsys):
    out = tmp_path / "out"
    rec = str(short_recording)
    assert "does not exist" in _bad([str(tmp_path / "missing.aedat")], capsys, out)
    garbage = tmp_path / "garbage.aedat"
    garbage.write_bytes(b"not an event file\n" * 10)
    assert "no known event format" in _bad([str(garbage)], capsys, out)
    truncated = tmp_path / "truncated.aedat"
    truncated.write_bytes(short_recording.read_bytes()[: 3383 + 8 * 100 + 5])  # header, 100 records, 5 stray bytes
    assert "truncated.aedat" in _bad([str(truncated)], capsys, out)
    empty = tmp_path / "empty.npz"
    empty.write_bytes(b"")
    assert "empty" in _bad([str(empty)], capsys, out)
    header_only = tmp_path / "header_only.aedat"
    header_only.write_bytes(short_recording.read_bytes()[:3383])
    assert "holds no events" in _bad([str(header_only)], capsys, out)
    assert "--tau1 must be < --tau2" in _bad([rec, "--tau1", "60000", "--tau2", "5000"], capsys, out)
    assert "--tau1 must be < --tau2" in _bad([rec, "--tau1", "5000", "--tau2", "5000"], capsys, out)
    assert "--eps must be > 0" in _bad([rec, "--eps", "-5"], capsys, out)
    assert "--r must be > 0" in _bad([rec, "--r", "0"], capsys, out)
    assert "multiple of packet_us" in _bad([rec, "--window-us", "1500"], capsys, out)
    assert "--filter must be one of" in _bad([rec, "--filter", "gaussian"], capsys, out)


def test_bad_input_in_a_real_process(tmp_path):
    """The installed command line: exit code 2, one line on stderr, no traceback."""
    proc = subprocess.run(
        [sys.executable, "-m", "evservo.cli", "replay", str(tmp_path / "nope.aedat")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"evservo replay: error: event file {tmp_path / 'nope.aedat'} does not exist"
    ]
