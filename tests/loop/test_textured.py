"""The textured robot top (``robot_top = "textured"``): its geometry as written in the URDF, and
the transitions it yields against an independent model of its two lines.

Reference (``tests/area_model.py``): an ideal pixel of the DVS's footprint on the top's plane (4.8 mm)
averaging the URDF's boxes as they slide under it, with the sensor's threshold of 0.2 in log units.
With area coverage a line of width b = 5 mm is not a step: the band transitions it gives last 5.6 mm
of travel at the front line (ON→OFF, white → dark grey) and 4.0–5.1 mm at the back line (OFF→ON,
black → dark grey, depending on where the slanted line crosses the pixel), against b under point
sampling. The closed loop runs with the arm still and the sensor ideal (no mismatch, no noise), as
the model is. b and the line positions are read from the URDF, not from the generator.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import sys

import area_model as area_model_lib
import numpy as np
import pytest

from evservo.control.classical import classical_features
from evservo.control.desired import default_sd_path, load_sd
from evservo.events import us_to_seconds
from evservo.loop import BUILTIN, DVS, ClosedLoop, builtin
from evservo.loop.scenario_toml import scenario_from_dict
from evservo.sensor import SensorConfig
from evservo.world import assets
from evservo.world.cameras import project_points
from evservo.world.sim import World, WorldConfig

pytestmark = pytest.mark.slow  # closed-loop runs of simulated seconds

SPEED_M_S = 0.2
ACCEL_M_S2 = 5.0  # the built-in sudden start's
TABLE_LEVEL = 0.5
TOP = area_model_lib.top_boxes(assets.urdf_path(assets.MOBILE_ROBOT_TEXTURED_URDF))
FRONT_M = max(b[1] for b in TOP)
LINE_M = next(b[1] - b[0] for b in TOP if math.isclose(b[1], FRONT_M))  # the white line at the front edge
BLACK = [b for b in TOP if b[4] < 0.1]
PIXEL_M = 0.54 / (64 / math.tan(math.radians(59.3 / 2)))  # a DVS pixel's footprint on the top, 0.54 m away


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
        for b in TOP[i + 1 :]:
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
def area_model():
    """The model's band transitions over the lateral offsets of a pixel on the top: (length m, dp, x m)."""
    boxes = TOP
    out = []
    for y in np.linspace(-0.055, 0.055, 45):
        out += [
            (t.length_m, t.dp, 0.1 - t.end_m)
            for t in area_model_lib.transitions(boxes, y, PIXEL_M)
            if t.length_m < 3 * LINE_M
        ]
    return np.array(out)


@pytest.fixture(scope="module")
def still_run():
    """The arm held still (stage 1) while the textured robot starts suddenly to SPEED_M_S; ideal sensor."""
    sc = builtin("sudden-start-textured").with_overrides(speed_m_s=SPEED_M_S, duration_s=1.0)
    sc = dataclasses.replace(
        sc.with_settings(forced_stage=1), sensor=SensorConfig(threshold_sigma=0.0, noise_rate_hz=0.0)
    )
    loop = ClosedLoop(sc, sd={})
    w = loop.world
    K, T = w.intrinsics(DVS), w.camera_pose(DVS)
    top_z = w.config.table_height_m + w.robot_top_height_m(0)  # the top's plane (the AABB is padded by 1 mm)
    rows, avfs, first_avf_s = [], [], None
    while loop.snapshot.sim_time_s < sc.duration_s - 1e-9:
        snap = loop.step()
        res = snap.pipeline_result
        rows += [(tr["t"], tr["dt"], tr["dp"], tr["x"], c) for tr, c in zip(res.transitions, res.classes)]
        if snap.sim_time_s > sc.target.motion_onset_s:
            avfs.append(res.avf)
            if res.avf is not None and first_avf_s is None:
                first_avf_s = snap.sim_time_s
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
    return {
        "t_s": t_s,
        "dt_s": tr[:, 1] * 1e-6,
        "dp": tr[:, 2],
        "cls": tr[:, 4],
        "along_m": (tr[:, 3] - u) * m_per_px,
        "travel_m": travel,
        "onset_s": sc.target.motion_onset_s,
        "m_per_px": m_per_px,
        "avfs": avfs,
        "sample_s": loop.dt_s,
        "first_avf_travel_m": math.inf if first_avf_s is None else _travel(sc, first_avf_s),
    }


def _travel(sc, t_s: float) -> float:
    """How far (m) the target robot has moved from its start at ``t_s``."""
    a, b = sc.target.state_at(0.0), sc.target.state_at(t_s)
    return math.hypot(b.x_m - a.x_m, b.y_m - a.y_m)


def _cruising_band(run):
    cruise = run["t_s"] > run["onset_s"] + SPEED_M_S / ACCEL_M_S2 + 2 * LINE_M / SPEED_M_S
    return cruise & (run["cls"] == 1)


def test_band_transitions_last_as_the_area_model_says(still_run, area_model):
    """Each group's mean length of travel (Δt × v) against the model: the front line's ON→OFF ones are
    5.6 mm in the model at every lateral offset (the sim within a tenth of a millimetre), the back line's
    OFF→ON ones 4.0–5.1 mm depending on the offset, so their mean must lie in that range (widened by one
    DVS sample's travel, 0.2 mm)."""
    band = _cruising_band(still_run)
    sample_m = SPEED_M_S * still_run["sample_s"]
    for dp in (-1, 1):
        run = still_run["dt_s"][band & (still_run["dp"] == dp)] * SPEED_M_S
        model = area_model[area_model[:, 1] == dp, 0]
        assert run.size > 200
        assert model.min() - sample_m <= run.mean() <= model.max() + sample_m
    front = area_model[area_model[:, 1] == -1, 0]
    assert np.ptp(front) < 0.0002 and np.mean(
        still_run["dt_s"][band & (still_run["dp"] == -1)]
    ) * SPEED_M_S == pytest.approx(front.mean(), abs=0.0001)


def test_the_two_band_groups_lie_on_the_two_lines_in_the_avf_order(still_run, area_model):
    band = _cruising_band(still_run)
    along, dp = still_run["along_m"][band], still_run["dp"][band]
    px = still_run["m_per_px"]
    for group in (-1, 1):  # where the model's transitions end, robot frame: the lines' trailing parts
        model_x = np.median(area_model[area_model[:, 1] == group, 2])
        assert np.median(along[dp == group]) == pytest.approx(model_x, abs=px)
    assert np.count_nonzero(dp == -1) > 100 and np.count_nonzero(dp == 1) > 100
    valid = [a for a in still_run["avfs"] if a is not None]
    assert len(valid) > 0.6 * len(still_run["avfs"])
    # P1 (ON→OFF) ahead of P2: the AVF's axis points along the heading (image +x), 0.09 m long
    orientations = np.abs([a.orientation_rad for a in valid])
    assert np.percentile(orientations, 95) < 0.15
    assert np.median([a.axis_length_px for a in valid]) == pytest.approx(FRONT_M / px, abs=2.5)


def test_no_avf_before_the_line_width_of_travel_and_one_soon_after(still_run):
    """The band needs b of travel, not the 0.09 m of a two-tone half: no AVF exists before the robot
    has moved b (to within a pixel), and the first comes within a few pixels more (measured here:
    8.0 mm at 0.2 m/s, both groups needing five transitions)."""
    travel, px = still_run["first_avf_travel_m"], still_run["m_per_px"]
    assert LINE_M - px <= travel <= LINE_M + 2 * px
    assert travel < 0.09 / 4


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
    same = dataclasses.replace(
        textured, name=plain.name, robot_top="two_tone", description=plain.description, settings=plain.settings
    )
    assert same == plain  # only the top, its name and its event gain differ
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
