"""The URDFs in assets/urdf/: the PA10-7C against its DH table and data-sheet limits, the mobile
robot's two-tone top, the table's top plane; and that the committed files match make_urdf.py."""

from __future__ import annotations

import importlib.util
import math
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pybullet as p
import pytest

from evservo.world import assets

# The PA10-7C specification (issue 3): standard DH with a = 0, limits in degrees, speeds in rad/s.
DH_D = [0.315, 0.0, 0.45, 0.0, 0.5, 0.0, 0.08]
DH_ALPHA_DEG = [-90, 90, -90, 90, -90, 90, 0]
LIMITS_DEG = [177, 91, 174, 137, 255, 165, 360]
SPEED_RAD_S = [1.0, 1.0, 2.0, 2.0, 2 * math.pi, 2 * math.pi, 2 * math.pi]


def _dh_flange(q: np.ndarray) -> np.ndarray:
    """Flange pose by the textbook standard-DH product Rz(q) Tz(d) Rx(alpha), independent of the URDF."""
    T = np.eye(4)
    for qi, d, alpha in zip(q, DH_D, np.radians(DH_ALPHA_DEG)):
        c, s, ca, sa = math.cos(qi), math.sin(qi), math.cos(alpha), math.sin(alpha)
        T = T @ np.array([[c, -s * ca, s * sa, 0], [s, c * ca, -c * sa, 0], [0, sa, ca, d], [0, 0, 0, 1]])
    return T


def _root(name: str) -> ET.Element:
    return ET.parse(assets.urdf_path(name)).getroot()


def test_pa10_joints_axes_limits_and_speeds_as_specified():
    root = _root(assets.PA10_URDF)
    revolute = [j for j in root.iter("joint") if j.get("type") == "revolute"]
    assert [j.get("name") for j in revolute] == list(assets.ARM_JOINT_NAMES)
    for joint, lim_deg, speed in zip(revolute, LIMITS_DEG, SPEED_RAD_S):
        assert np.allclose([float(v) for v in joint.find("axis").get("xyz").split()], [0, 0, 1])
        limit = joint.find("limit")
        assert float(limit.get("lower")) == pytest.approx(-math.radians(lim_deg), abs=1e-8)
        assert float(limit.get("upper")) == pytest.approx(math.radians(lim_deg), abs=1e-8)
        assert float(limit.get("velocity")) == pytest.approx(speed, abs=1e-8)


def test_pa10_forward_kinematics_matches_the_dh_table():
    model = pin.buildModelFromUrdf(str(assets.pa10_urdf()))
    data = model.createData()
    flange = model.getFrameId(assets.FLANGE_FRAME)
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        pin.framesForwardKinematics(model, data, q)
        assert np.allclose(data.oMf[flange].homogeneous, _dh_flange(q), atol=1e-8)


def test_pa10_masses_and_inertias_are_physical():
    root = _root(assets.PA10_URDF)
    total = 0.0
    for link in root.iter("link"):
        inertial = link.find("inertial")
        mass = float(inertial.find("mass").get("value"))
        a = {k: float(v) for k, v in inertial.find("inertia").attrib.items()}
        inertia = np.array(
            [[a["ixx"], a["ixy"], a["ixz"]], [a["ixy"], a["iyy"], a["iyz"]], [a["ixz"], a["iyz"], a["izz"]]]
        )
        principal = np.linalg.eigvalsh(inertia)
        assert mass > 0 and principal.min() > 0, link.get("name")
        # triangle inequality of principal moments (any rigid body satisfies it)
        assert principal[0] + principal[1] >= principal[2] * (1 - 1e-9), link.get("name")
        total += mass
    assert 30.0 <= total <= 40.0  # PA10-7C: ~35 kg


def test_camera_frames_sit_side_by_side_on_the_flange_looking_along_it():
    model = pin.buildModelFromUrdf(str(assets.pa10_urdf()))
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(7))
    flange = data.oMf[model.getFrameId(assets.FLANGE_FRAME)]
    dvs, rgb = (flange.actInv(data.oMf[model.getFrameId(f)]) for f in assets.CAMERA_FRAMES)
    for cam in (dvs, rgb):
        assert np.allclose(cam.rotation, np.eye(3))  # optical z = flange z (forward, out of the flange)
        assert 0.0 < cam.translation[2] < 0.15
    gap = dvs.translation - rgb.translation
    assert 0.03 <= np.linalg.norm(gap) <= 0.10  # a few cm apart
    assert abs(gap[2]) < 1e-9  # side by side


def _visuals(name: str) -> list[tuple[np.ndarray, np.ndarray, tuple]]:
    """(xyz, box size, rgba) of every box visual of the root link of URDF ``name``."""
    out = []
    for visual in _root(name).find("link").iter("visual"):
        box = visual.find("geometry/box")
        if box is None:
            continue
        xyz = np.array([float(v) for v in visual.find("origin").get("xyz").split()])
        size = np.array([float(v) for v in box.get("size").split()])
        rgba = tuple(float(v) for v in visual.find("material/color").get("rgba").split())
        out.append((xyz, size, rgba))
    return out


def test_mobile_robot_top_is_white_in_front_and_black_behind():
    boxes = _visuals(assets.MOBILE_ROBOT_URDF)
    top_z = max(xyz[2] + size[2] / 2 for xyz, size, _ in boxes)
    top = [(xyz, size, rgba) for xyz, size, rgba in boxes if math.isclose(xyz[2] + size[2] / 2, top_z)]
    front = [b for b in top if b[0][0] > 0]
    back = [b for b in top if b[0][0] < 0]
    assert len(front) == 1 and len(back) == 1
    assert min(front[0][2][:3]) >= 0.95 and max(back[0][2][:3]) <= 0.1
    lo = np.min([b[0] - b[1] / 2 for b in top], axis=0)
    hi = np.max([b[0] + b[1] / 2 for b in top], axis=0)
    assert hi[0] - lo[0] == pytest.approx(0.18, abs=0.02)  # length along +x heading
    assert hi[1] - lo[1] == pytest.approx(0.12, abs=0.02)
    assert top_z == pytest.approx(0.06, abs=0.01)


def test_table_top_is_the_link_origin_plane_and_mid_grey():
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(assets.table_urdf()), [0.3, -0.1, 0.25], useFixedBase=True, physicsClientId=client)
        lo, hi = p.getAABB(body, -1, physicsClientId=client)
        assert hi[2] == pytest.approx(0.25, abs=2e-3)  # top surface at the base z (AABB margin ~1 mm)
        assert hi[0] - lo[0] == pytest.approx(1.2, abs=5e-3) and hi[1] - lo[1] == pytest.approx(1.0, abs=5e-3)
    finally:
        p.disconnect(client)
    top = max(_visuals(assets.TABLE_URDF), key=lambda b: b[0][2] + b[1][2] / 2)
    assert all(0.4 <= c <= 0.6 for c in top[2][:3])


def test_committed_urdfs_match_their_generator(monkeypatch):
    spec = importlib.util.spec_from_file_location("make_urdf", assets.DEFAULT_ASSETS_DIR / "make_urdf.py")
    make_urdf = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "make_urdf", make_urdf)  # dataclasses look their module up there
    spec.loader.exec_module(make_urdf)
    for name, text in (
        (assets.PA10_URDF, make_urdf.pa10_urdf()),
        (assets.MOBILE_ROBOT_URDF, make_urdf.mobile_robot_urdf()),
        (assets.TABLE_URDF, make_urdf.table_urdf()),
    ):
        assert assets.urdf_path(name).read_text() == text, f"{name} is stale: run python assets/urdf/make_urdf.py"


def test_missing_urdf_names_the_file_and_the_fix(tmp_path, monkeypatch):
    monkeypatch.setenv(assets.ASSETS_ENV, str(tmp_path))
    with pytest.raises(FileNotFoundError, match=r"pa10\.urdf.*make_urdf\.py"):
        assets.pa10_urdf()
