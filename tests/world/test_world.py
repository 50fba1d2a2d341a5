"""The pybullet world: camera geometry against the renders, the home view, stepping, robots."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

import cv2
import numpy as np
import pybullet as p
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evservo.world import assets
from evservo.world.cameras import DVS128_SPEC, RGB_SPEC, CameraSpec
from evservo.world.sim import World, WorldConfig, project_points


@pytest.fixture(scope="module")
def empty_world():
    """The arm and the table, no mobile robot."""
    with World(WorldConfig(robot_poses=())) as world:
        yield world


def _red_marker(world: World, x: float, y: float, half_m: float) -> int:
    """A flat red square of side 2·half_m lying on the table top, centred at (x, y); its top at +1 mm."""
    c = world.client
    shape = p.createVisualShape(
        p.GEOM_BOX, halfExtents=[half_m, half_m, 0.0005], rgbaColor=[1, 0, 0, 1], physicsClientId=c
    )
    return p.createMultiBody(0, -1, shape, [x, y, world.config.table_height_m + 0.0005], physicsClientId=c)


@pytest.mark.parametrize("camera", assets.CAMERA_FRAMES)
def test_render_shows_points_where_the_pinhole_model_projects_them(empty_world, camera):
    """The pixels a marker covers are exactly those whose centres K puts inside its image (±0.1 px)."""
    world, half = empty_world, 0.02
    T, K = world.camera_pose(camera), world.intrinsics(camera)
    centroid_errors = []
    for x, y in ((0.65, -0.03), (0.75, 0.1), (0.52, -0.2), (0.8, -0.25), (0.61, 0.013)):
        body = _red_marker(world, x, y, half)
        try:
            image = world.render(camera)
        finally:
            p.removeBody(body, physicsClientId=world.client)
        rows, cols = np.nonzero((image[:, :, 0] > 200) & (image[:, :, 1] < 60))
        z = world.config.table_height_m + 0.001
        corners = np.array([[x + sx * half, y + sy * half, z] for sx in (-1, 1) for sy in (-1, 1)])
        uv, depth = project_points(K, T, corners)
        assert np.all(depth > 0)
        for covered, (lo, hi) in ((cols, (uv[:, 0].min(), uv[:, 0].max())), (rows, (uv[:, 1].min(), uv[:, 1].max()))):
            assert math.ceil(lo - 0.1) <= covered.min() <= math.ceil(lo + 0.1)
            assert math.floor(hi - 0.1) <= covered.max() <= math.floor(hi + 0.1)
        centre, _ = project_points(K, T, np.array([[x, y, z]]))
        centroid_errors.append([cols.mean() - centre[0, 0], rows.mean() - centre[0, 1]])
    assert np.all(np.abs(np.mean(centroid_errors, axis=0)) < 0.15)  # no half-pixel bias


def test_project_points_agrees_with_opencv():
    rng = np.random.default_rng(5)
    K = RGB_SPEC.intrinsics()
    rvec = rng.normal(size=3)
    tvec = np.array([0.1, -0.2, 1.5])
    R, _ = cv2.Rodrigues(rvec)
    T_camera_world = np.eye(4)
    T_camera_world[:3, :3], T_camera_world[:3, 3] = R, tvec
    points = rng.uniform(-0.5, 0.5, size=(50, 3))
    expected, _ = cv2.projectPoints(points, rvec, tvec, K, None)
    uv, depth = project_points(K, np.linalg.inv(T_camera_world), points)
    assert np.allclose(uv, expected[:, 0, :], atol=1e-9)
    assert np.allclose(depth, (points @ R.T + tvec)[:, 2])
    behind, _ = project_points(K, np.eye(4), np.array([[0.0, 0.0, -1.0]]))
    assert np.all(np.isnan(behind))


def test_intrinsics_reproduce_the_field_of_view():
    for spec in (DVS128_SPEC, RGB_SPEC):
        K = spec.intrinsics()
        assert math.degrees(2 * math.atan(spec.height / 2 / K[1, 1])) == pytest.approx(spec.fov_deg)
        assert K[0, 2] == (spec.width - 1) / 2 and K[1, 2] == (spec.height - 1) / 2
    # DVS128: 128 pixels of 40 µm behind a 4.5 mm lens
    assert DVS128_SPEC.intrinsics()[0, 0] == pytest.approx(4.5e-3 / 40e-6)
    assert (DVS128_SPEC.width, DVS128_SPEC.height, RGB_SPEC.width, RGB_SPEC.height) == (128, 128, 320, 240)
    with pytest.raises(ValueError, match="fov_deg"):
        CameraSpec(128, 128, 0.0)


def test_home_view_looks_straight_down_from_0_6_m_at_the_table(empty_world):
    world = empty_world
    world.set_joint_positions(world.config.home_q_rad)
    for camera in assets.CAMERA_FRAMES:
        T = world.camera_pose(camera)
        assert math.degrees(math.acos(np.clip(T[:3, 2] @ [0, 0, -1], -1, 1))) < 1.0
        assert T[2, 3] - world.config.table_height_m == pytest.approx(0.6, abs=0.01)
        image = world.render(camera)
        grey = np.all(np.abs(image.astype(int) - 127) <= 1, axis=2)
        assert grey.mean() > 0.99  # nothing but the uniformly lit mid-grey table top in view


def test_forward_motion_gives_brighter_darker_brighter_at_a_pixel():
    """Driving +x under the camera, a pixel on the path sees table → white front → black back → table."""
    with World(WorldConfig(robot_poses=((0.45, 0.0, 0.0),))) as world:
        T, K = world.camera_pose(assets.DVS_FRAME), world.intrinsics(assets.DVS_FRAME)
        uv, _ = project_points(K, T, np.array([[0.65, 0.0, 0.06]]))  # a point of the robot's top, x = 0.65
        u, v = np.rint(uv[0]).astype(int)
        levels = []
        for x in np.arange(0.45, 0.86, 0.02):
            world.set_robot_pose(0, float(x), 0.0, 0.0)
            levels.append(int(world.render(assets.DVS_FRAME)[v, u, 0]))
    runs = [levels[0]] + [b for a, b in zip(levels, levels[1:]) if b != a]
    assert runs == [127, 255, 12, 127]


def test_step_integrates_the_commanded_joint_velocities():
    """With motors stiff enough to reach any q̇ within a physics step (a large force cap), the world
    integrates the command exactly; no speed clipping in the world."""
    with World(WorldConfig(robot_poses=(), motor_force_nm=5000.0)) as world:
        q0 = world.joint_positions()
        qdot = np.array([0.3, -0.2, 0.5, 0.4, -1.0, 0.8, 2.0])
        for _ in range(50):
            world.step(qdot, 0.004)
        assert world.time_s == pytest.approx(0.2)
        # the velocity motors, solved directly (MLCP), track q̇ exactly
        assert np.allclose(world.joint_positions() - q0, qdot * 0.2, rtol=1e-6, atol=1e-9)
        q1 = world.joint_positions()
        world.step(np.zeros(7), 0.01)
        assert np.allclose(world.joint_positions(), q1, atol=1e-9)  # stops when told
        world.step(np.array([0, 0, 0, 0, 0, 0, 6.0]), 2.0)  # from -1.17 rad: would pass 2π
        assert world.joint_positions()[6] == pytest.approx(2 * math.pi, abs=1e-6)  # held at the W2 limit


def test_the_urdf_torques_bound_the_motors_and_the_arm_holds_itself():
    """By default each motor's torque is its URDF effort (the PA10-7C's rated torques): the arm holds
    its home pose against gravity, reaches a commanded speed only after a transient, and no joint's
    applied torque exceeds its effort."""
    import pybullet as p

    with World(WorldConfig(robot_poses=())) as world:
        efforts = world.joint_efforts_nm
        assert efforts.tolist() == pytest.approx([232, 232, 100, 100, 14.5, 14.5, 14.5])
        q0 = world.joint_positions()
        for _ in range(500):
            world.step(np.zeros(7), 0.001)
        assert np.abs(world.joint_positions() - q0).max() < 1e-9  # gravity does not move it
        qdot = world.joint_velocity_limits_rad_s.copy()  # every joint at its limit at once
        world.step(qdot, 0.001)
        assert np.any(world.joint_velocities() < 0.9 * qdot)  # not reached within one step: finite torques
        peak = np.zeros(7)
        for _ in range(200):
            world.step(qdot, 0.001)
            torques = [abs(st[3]) for st in p.getJointStates(world.arm_id, world._joints, physicsClientId=world.client)]
            peak = np.maximum(peak, torques)
        assert np.all(peak <= efforts * (1 + 1e-6))
        assert np.allclose(world.joint_velocities(), qdot, rtol=1e-3)  # reached after the transient


def test_a_urdf_without_joint_limits_is_a_clear_error(tmp_path, monkeypatch):
    from evservo.world import assets

    text = assets.pa10_urdf().read_text().replace('effort="232"', 'effort="0"', 1)
    for name in ("mobile_robot.urdf", "mobile_robot_textured.urdf", "table.urdf"):
        (tmp_path / name).write_text((assets.assets_dir() / name).read_text())
    (tmp_path / "pa10.urdf").write_text(text)
    monkeypatch.setenv(assets.ASSETS_ENV, str(tmp_path))
    with pytest.raises(ValueError, match=r"joints \['j1'\] lack a <limit effort=\.\.\. velocity=\.\.\.>"):
        World(WorldConfig(robot_poses=()))


def test_step_refuses_bad_input(empty_world):
    with pytest.raises(ValueError, match="whole multiple of physics_dt_s"):
        empty_world.step(np.zeros(7), 0.0015)
    with pytest.raises(ValueError, match="whole multiple"):
        empty_world.step(np.zeros(7), 0.0)
    with pytest.raises(ValueError, match="qdot must be 7"):
        empty_world.step(np.zeros(6), 0.001)
    with pytest.raises(ValueError, match="unknown camera"):
        empty_world.render("dvs")
    with pytest.raises(ValueError, match="physics_dt_s"):
        WorldConfig(physics_dt_s=0.5)
    with pytest.raises(ValueError, match="outside the joint limits"):
        World(WorldConfig(home_q_rad=(0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0)))


def test_runs_are_deterministic():
    def run() -> tuple[np.ndarray, bytes]:
        with World() as world:
            for k in range(30):
                world.step(np.array([0.1, 0.2, -0.1, 0.3, 0.2, -0.2, 0.5]) * math.sin(k / 5), 0.002)
                world.set_robot_pose(0, 0.6 + 0.005 * k, 0.01 * k, 0.02 * k)
            return world.joint_positions(), world.render(assets.DVS_FRAME).tobytes()

    (q_a, image_a), (q_b, image_b) = run(), run()
    assert np.array_equal(q_a, q_b) and image_a == image_b


@pytest.fixture(scope="module")
def two_robots():
    with World(WorldConfig(robot_poses=((0.5, 0.2, 0.0), (0.7, -0.2, 1.0)))) as world:
        yield world


def test_initial_robot_poses_come_from_the_config(two_robots):
    assert np.allclose(two_robots.robot_pose(0), (0.5, 0.2, 0.0)) and np.allclose(
        two_robots.robot_pose(1), (0.7, -0.2, 1.0)
    )
    with pytest.raises(ValueError, match="robot index"):
        two_robots.robot_pose(2)


@settings(max_examples=30, deadline=None)
@given(x=st.floats(0.1, 1.1), y=st.floats(-0.45, 0.45), yaw=st.floats(-10.0, 10.0))
def test_robot_pose_round_trips(two_robots, x, y, yaw):
    two_robots.set_robot_pose(1, x, y, yaw)
    got = two_robots.robot_pose(1)
    assert np.allclose(got[:2], (x, y), atol=1e-9)
    assert -math.pi <= got[2] <= math.pi and abs(math.remainder(got[2] - yaw, 2 * math.pi)) < 1e-6


def test_world_closes_its_client_and_reports_missing_urdfs(tmp_path, monkeypatch):
    world = World(WorldConfig(robot_poses=()))
    client = world.client
    with world:
        assert p.isConnected(client)
    assert not p.isConnected(client)
    world.close()  # idempotent
    monkeypatch.setenv(assets.ASSETS_ENV, str(tmp_path))
    with pytest.raises(FileNotFoundError, match=r"pa10\.urdf"):
        World()


def _urdf_top(urdf_path) -> tuple[float, float, float]:
    """(height_m, half_length_m, half_width_m) of the robot's top, read from the URDF's XML: the
    highest box faces of its base link's visuals (link frame: origin on the ground, x forward)."""
    boxes = []
    for visual in ET.parse(urdf_path).getroot().find("link").iter("visual"):
        box = visual.find("geometry/box")
        if box is not None:
            x, y, z = (float(v) for v in visual.find("origin").get("xyz").split())
            sx, sy, sz = (float(v) for v in box.get("size").split())
            boxes.append((z + sz / 2, abs(x) + sx / 2, abs(y) + sy / 2))
    height = max(b[0] for b in boxes)
    top = [b for b in boxes if math.isclose(b[0], height)]
    return height, max(b[1] for b in top), max(b[2] for b in top)


def _ray_z(world: World, x: float, y: float) -> float:
    """World z where a vertical ray from 0.3 m above the table first hits something (the arm stays higher)."""
    z0 = world.config.table_height_m
    hit = p.rayTest([x, y, z0 + 0.3], [x, y, z0 - 0.1], physicsClientId=world.client)[0]
    assert hit[0] >= 0, (x, y)
    return hit[3][2]


@pytest.mark.parametrize("top", assets.ROBOT_TOPS)
def test_set_robot_pose_puts_the_urdf_link_frame_on_the_table(top):
    """The URDF's link frame, not pybullet's centre of mass, lands at (x, y) on the table: the top is
    then at the URDF's height and its edges lie where the URDF puts them about (x, y), at any yaw
    (measured by ray casts against the placed body)."""
    height, half_l, half_w = _urdf_top(assets.mobile_robot_top_urdf(top))
    assert height == pytest.approx(0.06) and (half_l, half_w) == pytest.approx((0.09, 0.06))
    d = 1e-4  # 0.1 mm inside / outside each edge
    with World(WorldConfig(robot_poses=((0.6, 0.0, 0.0),), robot_top=top)) as world:
        z_table = world.config.table_height_m
        assert world.robot_top_height_m(0) == pytest.approx(height, abs=1e-12)
        for x, y, yaw in ((0.62, 0.05, 0.0), (0.7, -0.1, 0.7), (0.55, 0.15, -2.0), (0.66, -0.02, math.pi / 2)):
            world.set_robot_pose(0, x, y, yaw)
            assert np.allclose(world.robot_pose(0), (x, y, yaw), atol=1e-12)
            c, s = math.cos(yaw), math.sin(yaw)
            at = lambda a, b, x=x, y=y, c=c, s=s: (x + a * c - b * s, y + a * s + b * c)  # (a, b): robot frame, m
            # off the seams between the top's boxes (a ray down a seam reaches the chassis)
            assert _ray_z(world, *at(0.0123, 0.0037)) - z_table == pytest.approx(height, abs=1e-6)
            for a_sign, b_sign in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                half = half_l if a_sign else half_w
                for r, on_top in ((half - d, True), (half + d, False)):
                    a, b = (a_sign * r, 0.0037) if a_sign else (0.0123, b_sign * r)
                    z = _ray_z(world, *at(a, b)) - z_table
                    # Bullet's ray cast is a few µm off near a box's edge; off the top, z ≤ 0.05 m
                    assert (abs(z - height) < 1e-4) == on_top, (x, y, yaw, a, b, z)


def test_robot_pose_speaks_of_the_link_frame_for_a_turned_offset_inertial_frame(tmp_path, monkeypatch):
    """A URDF whose base inertial frame is offset and turned (rpy ≠ 0): the top box, placed from
    pybullet's own base (COM) pose and its collision frames, is level, centred over (x, y) at the
    URDF's height and headed ``yaw``; robot_pose reads back (x, y, yaw)."""
    for name in (assets.PA10_URDF, assets.TABLE_URDF):
        (tmp_path / name).write_text(assets.urdf_path(name).read_text())
    text = assets.urdf_path(assets.MOBILE_ROBOT_URDF).read_text()
    inertial = re.search(r'<inertial>\s*<origin xyz="[^"]*" rpy="[^"]*"/>', text).group(0)
    turned = re.sub(r"<origin [^>]*/>", '<origin xyz="0.03 -0.02 0.05" rpy="0.3 -0.2 0.9"/>', inertial)
    (tmp_path / assets.MOBILE_ROBOT_URDF).write_text(text.replace(inertial, turned, 1))
    monkeypatch.setenv(assets.ASSETS_ENV, str(tmp_path))
    height = _urdf_top(tmp_path / assets.MOBILE_ROBOT_URDF)[0]
    with World(WorldConfig(robot_poses=((0.6, 0.0, 0.0),))) as world:
        c = world.client
        assert np.allclose(p.getDynamicsInfo(world.robot_ids[0], -1, physicsClientId=c)[3], (0.03, -0.02, 0.05))
        for x, y, yaw in ((0.62, 0.05, 0.0), (0.7, -0.1, 0.7), (0.55, 0.15, -2.0)):
            world.set_robot_pose(0, x, y, yaw)
            assert np.allclose(world.robot_pose(0), (x, y, yaw), atol=1e-12)
            assert world.robot_top_height_m(0) == pytest.approx(height, abs=1e-12)
            com_pos, com_orn = p.getBasePositionAndOrientation(world.robot_ids[0], physicsClientId=c)
            R_com = np.array(p.getMatrixFromQuaternion(com_orn)).reshape(3, 3)
            tops = []  # the two top boxes (0.09 × 0.12 × 0.01) in the world
            for shape in p.getCollisionShapeData(world.robot_ids[0], -1, physicsClientId=c):
                if np.allclose(shape[3], (0.09, 0.12, 0.01)):
                    R = R_com @ np.array(p.getMatrixFromQuaternion(shape[6])).reshape(3, 3)
                    tops.append((np.asarray(com_pos) + R_com @ shape[5], R))
            assert len(tops) == 2
            centre = (tops[0][0] + tops[1][0]) / 2
            assert np.allclose(centre, (x, y, world.config.table_height_m + height - 0.005), atol=1e-9)
            for _, R in tops:
                assert np.allclose(
                    R, [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]], atol=1e-9
                )


QUIET_WORLD = """
import contextlib, io, sys
from evservo.world.sim import World
mode = sys.argv[1]
print("before", flush=True)
captured = io.StringIO()
with contextlib.redirect_stdout(captured) if mode == "captured" else contextlib.nullcontext():
    World().close()
    print("ours, captured" if mode == "captured" else "ours")
print("after" + (f" ({captured.getvalue().strip()})" if mode == "captured" else ""))
"""


@pytest.mark.parametrize("mode", ["real", "captured"])
def test_pybullets_solver_lines_stay_off_stdout_and_ours_stay_in_order(mode):
    """pybullet prints 'switched solver' from C at every world: hidden on descriptor 1, also when Python's
    stdout is captured (a notebook, ``contextlib.redirect_stdout``), which C does not write to."""
    proc = subprocess.run([sys.executable, "-c", QUIET_WORLD, mode], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = [line for line in proc.stdout.splitlines() if not line.startswith("pybullet build time")]
    expected = ["before", "after (ours, captured)"] if mode == "captured" else ["before", "ours", "after"]
    assert lines == expected, proc.stdout
