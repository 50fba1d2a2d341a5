"""The textured robot top (``robot_top = "textured"``): its geometry as written in the URDF, and
the transitions it yields against the analytic expectations of its two lines.

Analytic case (arm still, the robot crossing at v after a sudden start): a pixel's band
transitions come from the two lines of width b, so their Δt is b / v on average (each pixel sees
a line for the whole number of DVS samples just below or above b / (v·T), in proportion), the
ON→OFF ones lie on the front line (0.09 − b ahead of the robot's centre) and the OFF→ON ones on
the back line (b behind it), and the first of them needs only b of travel, not the 0.09 m
of a two-tone half. b and the line positions are read from the URDF, not from the generator.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from evservo.control.classical import classical_features
from evservo.desired import default_sd_path, load_sd
from evservo.events import us_to_seconds
from evservo.loop import DVS, ClosedLoop
from evservo.world import assets
from evservo.world.cameras import project_points
from evservo.world.scenario_toml import scenario_from_dict
from evservo.world.scenarios import BUILTIN, builtin
from evservo.world.sim import World, WorldConfig

SPEED_M_S = 0.2
ACCEL_M_S2 = 5.0  # the built-in sudden start's
TABLE_LEVEL = 0.5
LUMA = np.array([0.299, 0.587, 0.114])


def _top_boxes() -> list[tuple[float, float, float, float, float]]:
    """(x_lo, x_hi, y_lo, y_hi, luma) of the boxes forming the robot's top surface (robot frame, m)."""
    root = ET.parse(assets.urdf_path(assets.MOBILE_ROBOT_TEXTURED_URDF)).getroot()
    boxes = []
    for visual in root.find("link").iter("visual"):
        box = visual.find("geometry/box")
        if box is None:
            continue
        x, y, z = (float(v) for v in visual.find("origin").get("xyz").split())
        sx, sy, sz = (float(v) for v in box.get("size").split())
        rgba = np.array([float(v) for v in visual.find("material/color").get("rgba").split()])
        boxes.append((x - sx / 2, x + sx / 2, y - sy / 2, y + sy / 2, z + sz / 2, float(LUMA @ rgba[:3])))
    top_z = max(b[4] for b in boxes)
    return [(b[0], b[1], b[2], b[3], b[5]) for b in boxes if math.isclose(b[4], top_z)]


TOP = _top_boxes()
FRONT_M = max(b[1] for b in TOP)
LINE_M = next(b[1] - b[0] for b in TOP if math.isclose(b[1], FRONT_M))  # the white line at the front edge
BLACK = [b for b in TOP if b[4] < 0.1]


def test_committed_textured_urdf_matches_its_generator(monkeypatch):
    spec = importlib.util.spec_from_file_location("make_urdf", assets.DEFAULT_ASSETS_DIR / "make_urdf.py")
    make_urdf = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "make_urdf", make_urdf)
    spec.loader.exec_module(make_urdf)
    committed = assets.urdf_path(assets.MOBILE_ROBOT_TEXTURED_URDF).read_text()
    assert committed == make_urdf.mobile_robot_textured_urdf(), "stale: run python assets/urdf/make_urdf.py"


def test_top_tiles_the_rectangle_with_two_thin_lines_and_a_bright_front():
    area = sum((b[1] - b[0]) * (b[3] - b[2]) for b in TOP)
    assert area == pytest.approx(0.18 * 0.12, rel=1e-9)
    for i, a in enumerate(TOP):  # no two boxes overlap, so together they tile the 0.18 × 0.12 top
        for b in TOP[i + 1:]:
            overlap = max(0.0, min(a[1], b[1]) - max(a[0], b[0])) * max(0.0, min(a[3], b[3]) - max(a[2], b[2]))
            assert overlap < 1e-12
    assert FRONT_M == pytest.approx(0.09) and min(b[0] for b in TOP) == pytest.approx(-0.09)
    # one DVS pixel at the top's depth is ~5 mm: the lines are about one pixel wide, not thinner
    assert 0.004 <= LINE_M <= 0.006
    assert all((b[1] - b[0]) == pytest.approx(LINE_M) for b in BLACK)
    assert all(abs((b[0] + b[1]) / 2) < 0.012 for b in BLACK)  # the back line runs about the mid-line
    # the classical extractor segments |I − table| > 0.15 and takes the bright side as the front
    assert all(abs(b[4] - TABLE_LEVEL) >= 0.2 for b in TOP)
    bright = np.array([b for b in TOP if b[4] > TABLE_LEVEL + 0.15])
    bright_area = (bright[:, 1] - bright[:, 0]) * (bright[:, 3] - bright[:, 2])
    assert bright[:, 0].min() > -0.006  # bright only ahead of the back line
    assert (bright_area @ (bright[:, 0] + bright[:, 1]) / 2) / bright_area.sum() > 0.02  # its centroid well ahead


@pytest.fixture(scope="module")
def still_run():
    """The arm held still (stage 1) while the textured robot starts suddenly to SPEED_M_S."""
    sc = builtin("sudden-start-textured").with_overrides(speed_m_s=SPEED_M_S, duration_s=1.0)
    # The analytic case is point sampling: a pixel switches when an edge crosses its centre. Under the
    # fast renderer's area coverage a 5 mm line on a 4.8 mm pixel ramps the pixel up and down instead
    # (measured at 0.2 m/s: band Δt 27.6 ms, not 25; AVF orientation up to 0.21 rad), so this case
    # keeps the TinyRenderer until its expectations are derived for area coverage.
    sc = dataclasses.replace(sc, forced_stage=1, renderer="pybullet")
    loop = ClosedLoop(sc, sd={})
    w = loop.world
    K, T = w.intrinsics(DVS), w.camera_pose(DVS)
    top_z = w.config.table_height_m + w.robot_top_height_m(0)  # the top's plane (the AABB is padded by 1 mm)
    rows, avfs = [], []
    while loop.snapshot.sim_time_s < sc.duration_s - 1e-9:
        snap = loop.step()
        res = snap.pipeline_result
        rows += [(tr["t"], tr["dt"], tr["dp"], tr["x"], c) for tr, c in zip(res.transitions, res.classes)]
        if snap.sim_time_s > sc.target.motion_onset_s:
            avfs.append(res.avf)
    loop.close()
    tr = np.array(rows, dtype=np.float64).reshape(-1, 5)
    t_s = us_to_seconds(tr[:, 0].astype(np.int64))
    states = [sc.target.state_at(t) for t in t_s]
    centre = np.array([[s.x_m, s.y_m, top_z] for s in states]).reshape(-1, 3)
    u = project_points(K, T, centre)[0][:, 0]
    m_per_px = (T[2, 3] - top_z) / K[0, 0]
    start = sc.target.state_at(0.0)
    travel = np.array([math.hypot(s.x_m - start.x_m, s.y_m - start.y_m) for s in states])
    # the robot heads −90° (world −y), which is image +x: the along-heading offset is x − u
    return {"t_s": t_s, "dt_s": tr[:, 1] * 1e-6, "dp": tr[:, 2], "cls": tr[:, 4], "along_m": (tr[:, 3] - u) * m_per_px,
            "travel_m": travel, "onset_s": sc.target.motion_onset_s, "m_per_px": m_per_px, "avfs": avfs,
            "sample_s": loop.dt_s}


def _cruising_band(run):
    cruise = run["t_s"] > run["onset_s"] + SPEED_M_S / ACCEL_M_S2 + 2 * LINE_M / SPEED_M_S
    return cruise & (run["cls"] == 1)


def test_band_transitions_last_the_line_width_over_the_speed(still_run):
    band = _cruising_band(still_run)
    dt = still_run["dt_s"][band]
    assert dt.size > 200
    expected = LINE_M / SPEED_M_S  # 25 ms: 3.1 DVS samples
    assert dt.mean() == pytest.approx(expected, rel=0.03)
    assert np.mean(np.abs(dt - expected) <= still_run["sample_s"]) > 0.95


def test_the_two_band_groups_lie_on_the_two_lines_in_the_avf_order(still_run):
    band = _cruising_band(still_run)
    along, dp = still_run["along_m"][band], still_run["dp"][band]
    on_off, off_on = np.median(along[dp == -1]), np.median(along[dp == 1])
    px = still_run["m_per_px"]
    assert on_off == pytest.approx(FRONT_M - LINE_M, abs=px)  # front line's trailing edge
    assert off_on == pytest.approx(-LINE_M, abs=px)  # back line's trailing edge, on the axis
    assert np.count_nonzero(dp == -1) > 100 and np.count_nonzero(dp == 1) > 100
    valid = [a for a in still_run["avfs"] if a is not None]
    assert len(valid) > 0.6 * len(still_run["avfs"])
    for avf in valid:  # P1 (ON→OFF) ahead of P2: the AVF's axis points along the heading (image +x)
        assert abs(avf.orientation_rad) < 0.15
        assert avf.axis_length_px == pytest.approx(FRONT_M / px, abs=2.5)  # the lines' trailing edges: 0.09 m


def test_the_first_transitions_need_the_line_width_of_travel_not_half_the_top(still_run):
    """A transition of two motion events (both after the onset) needs b of travel at least (less
    the one DVS sample an event time lies in); one that comes sooner pairs an event from before the
    onset, when nothing moved: shot noise the filter kept.

    Measured here (0.2 m/s, seed 0, the top at its URDF height 0.06 m): the first motion pair at
    4.97 mm of travel, the 30th at 8.36 mm; before them one transition at 2.09 mm whose first event
    is from t = 0.141 s (Δt 388 ms, in the band). With the top sunk to 0.020 m (before
    set_robot_pose placed the URDF link frame) no such noise pair came first.
    """
    run = still_run
    after = run["t_s"] > run["onset_s"]
    motion = after & (run["t_s"] - run["dt_s"] > run["onset_s"])
    travel = np.sort(run["travel_m"][motion])
    one_sample_m = SPEED_M_S * run["sample_s"]  # the event time lies within the sample of the crossing
    assert LINE_M - one_sample_m <= travel[0] <= LINE_M + run["m_per_px"]
    assert travel[29] < LINE_M + 2 * run["m_per_px"]  # 30 transitions (the histogram's minimum)
    assert travel[29] < 0.09 / 4
    early = after & (run["travel_m"] < LINE_M - one_sample_m)
    assert np.all(run["t_s"][early] - run["dt_s"][early] < run["onset_s"])
    assert np.count_nonzero(early) <= 0.01 * np.count_nonzero(after)  # noise pairs are rare


def test_frame_camera_sees_the_textured_top_as_the_two_tone_one():
    feats = {}
    for top in assets.ROBOT_TOPS:
        with World(WorldConfig(robot_poses=((0.64, 0.02, math.radians(-70.0)),), robot_top=top)) as w:
            feats[top] = classical_features(w.render(assets.RGB_FRAME))
    a, b = feats["two_tone"], feats["textured"]
    assert a is not None and b is not None
    assert np.allclose(a.centre_px, b.centre_px, atol=0.5)
    assert b.orientation_rad == pytest.approx(a.orientation_rad, abs=0.02)
    assert b.area_px == pytest.approx(a.area_px, rel=0.02)


def test_the_robot_top_is_a_scenario_choice_with_the_two_tone_default(tmp_path):
    assert WorldConfig().robot_top == "two_tone"
    for name in BUILTIN:
        assert builtin(name).robot_top == ("textured" if name == "sudden-start-textured" else "two_tone")
    plain, textured = builtin("sudden-start"), builtin("sudden-start-textured")
    assert dataclasses.replace(textured, name=plain.name, robot_top="two_tone", description=plain.description) == plain
    sc = scenario_from_dict({"scenario": {"extends": "line", "robot_top": "textured"}})
    assert sc.robot_top == "textured" and sc.name == "line"
    with pytest.raises(ValueError, match=r"scenario\.robot_top must be one of \('two_tone', 'textured'\)"):
        scenario_from_dict({"scenario": {"extends": "line", "robot_top": "striped"}})
    with pytest.raises(ValueError, match=r"scenario\.robot_top must be a string"):
        scenario_from_dict({"scenario": {"extends": "line", "robot_top": 1}})
    with pytest.raises(ValueError, match=r"WorldConfig\.robot_top must be one of"):
        WorldConfig(robot_top="checkered")


def test_the_textured_scenario_servoes_on_its_own_sd():
    sd = load_sd(default_sd_path("textured"))
    loop = ClosedLoop(builtin("sudden-start-textured"))
    try:
        assert np.array_equal(loop.sd[DVS].points_px, sd[DVS].points_px)
        assert not np.array_equal(loop.sd[DVS].points_px, load_sd(default_sd_path("two_tone"))[DVS].points_px)
    finally:
        loop.close()
    p1, p2 = sd[DVS].points_px[:2]
    assert p1[0] - p2[0] > 15  # captured heading −90° (image +x): P1 on the front line, ~90 mm ahead
    with pytest.raises(ValueError, match="robot_top must be one of"):
        default_sd_path("striped")
