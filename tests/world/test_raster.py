"""The fast renderer (evservo.world.raster) against the TinyRenderer, against geometry, and its API."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pybullet as p
import pytest
from evservo.scene_setup import add_table_surround
from evservo.world.scenarios import builtin
from hypothesis import given, settings
from hypothesis import strategies as st

from evservo.sensor import rgb_to_intensity
from evservo.world import assets
from evservo.world.cameras import CameraSpec, project_points, render
from evservo.world.raster import REC601_LUMA, RENDERERS, RasterConfig
from evservo.world.sim import World, WorldConfig

GREYS = (0.5, 0.2)
"""The table and surround are re-coloured to these greys to tell the robot from its background."""
DVS, RGB = assets.DVS_FRAME, assets.RGB_FRAME


def _recolour(world: World, parts, grey: float) -> None:
    """Give every visual shape of each (body, link) in ``parts`` the colour ``grey``."""
    for body, link in parts:
        p.changeVisualShape(body, link, rgbaColor=[grey, grey, grey, 1.0], physicsClientId=world.client)
    world.refresh_render_scene()


def _background(world: World, surround: int, wheels: bool) -> list:
    """(body, link) pairs that count as background: table and surround, and the robot's wheels when
    ``wheels`` (the TinyRenderer draws cylinders ~1 mm too large, see test_agrees_with_tinyrenderer)."""
    parts = [(world.table_id, -1), (surround, -1)]
    if wheels:
        robot = world.robot_ids[0]
        parts += [(robot, link) for link in range(p.getNumJoints(robot, physicsClientId=world.client))]
    return parts


def _coverage_fast(world: World, camera: str, parts) -> np.ndarray:
    """Per pixel, the fraction of it the robot covers, from two fast float renders with the background
    at two greys: I = robot + (1 − c)·grey, exactly, so c = 1 − ΔI / Δgrey."""
    images = []
    for grey in GREYS:
        _recolour(world, parts, grey)
        images.append(world.render_intensity(camera))
    _recolour(world, parts, GREYS[0])
    return 1.0 - (images[0] - images[1]) / (GREYS[0] - GREYS[1])


def _coverage_tiny(world: World, camera: str, parts, factor: int = 1) -> np.ndarray:
    """The TinyRenderer's robot mask (pixels that keep their colour when the background changes),
    rendered ``factor`` times finer and averaged over each pixel's ``factor`` × ``factor`` samples."""
    spec, T = world.camera_spec(camera), world.camera_pose(camera)
    fine = CameraSpec(spec.width * factor, spec.height * factor, spec.fov_deg, spec.near_m, spec.far_m)
    images = []
    for grey in GREYS:
        _recolour(world, parts, grey)
        images.append(render(world.client, fine, T))
    _recolour(world, parts, GREYS[0])
    mask = np.all(images[0] == images[1], axis=2).astype(float)
    return mask.reshape(spec.height, factor, spec.width, factor).mean(axis=(1, 3))


def _moments(c: np.ndarray, axes) -> np.ndarray:
    """(centroid u, v, area, half extent along each of ``axes``) of coverage map ``c`` in pixels; the
    half extent is √(3·variance), the half length of a uniform bar with that spread."""
    rows, cols = np.mgrid[: c.shape[0], : c.shape[1]]
    area = c.sum()
    centre = np.array([(cols * c).sum(), (rows * c).sum()]) / area
    offsets = np.stack([cols - centre[0], rows - centre[1]], axis=-1)
    halves = [math.sqrt(3.0 * (c * (offsets @ a) ** 2).sum() / area) for a in axes]
    return np.array([*centre, area, *halves])


def _robot_axes(world: World, camera: str) -> list[np.ndarray]:
    """Image directions (unit) of the robot's heading and of its left, at its top's height."""
    x, y, yaw = world.robot_pose(0)
    top = world.config.table_height_m + world.robot_top_height_m(0)
    pts = np.array([[x, y, top], [x + 0.01 * math.cos(yaw), y + 0.01 * math.sin(yaw), top]])
    uv, _ = project_points(world.intrinsics(camera), world.camera_pose(camera), pts)
    ahead = (uv[1] - uv[0]) / np.linalg.norm(uv[1] - uv[0])
    return [ahead, np.array([-ahead[1], ahead[0]])]


def _random_scene(world: World, rng: np.random.Generator) -> None:
    """The arm within 2° per joint of home, the robot within 4 cm of the cameras' common view centre, any heading."""
    world.set_joint_positions(np.asarray(world.config.home_q_rad) + np.radians(rng.uniform(-2.0, 2.0, 7)))
    centre = np.mean([world.camera_pose(c)[:2, 3] for c in (DVS, RGB)], axis=0)
    x, y = centre + rng.uniform(-0.04, 0.04, 2)
    world.set_robot_pose(0, float(x), float(y), float(rng.uniform(-math.pi, math.pi)))


@pytest.fixture(scope="module", params=assets.ROBOT_TOPS)
def scene(request):
    """A world with the closed loop's surround and one robot with the given top: (world, surround id)."""
    with World(WorldConfig(robot_top=request.param)) as world:
        yield world, add_table_surround(world)


EDGE_TOLERANCE_PX = 0.5
"""The edges of the robot's top must agree with the TinyRenderer's to half a pixel."""
MEAN_LUMA_DIFFERENCE_LEVELS = {DVS: 0.6, RGB: 0.4}
"""Bound on the mean |luma difference| (8-bit levels) between the fast and the TinyRenderer images.
Flat regions agree exactly (both truncate the material colours to 8 bits); the difference lives on
edges, where the TinyRenderer samples each pixel's centre and the fast renderer averages over its
square. For an edge of contrast Δ crossing a pixel at a uniformly random offset that averages
Δ/4 per pixel of edge length; the robot's outline and the textured top's internal lines make
~25 000 level·px of Δ·length in the 128 × 128 DVS image (0.4 levels over 16 384 pixels) and, 2.6×
longer in 4.7× as many pixels, ~0.25 levels in the 320 × 240 image. Measured over 40 random scenes:
at most 0.46 (DVS) and 0.25 (RGB); the bounds leave room for the spread of edge offsets. (Measured
edge agreement over the same scenes: centroids within 0.09 px, half extents 0.10 px, outline 0.06 px.)"""


@pytest.mark.parametrize("seed", range(4))
def test_agrees_with_tinyrenderer_at_random_poses(scene, seed):
    """The robot's top has its edges where the TinyRenderer puts them (silhouette centroid, half extents
    along and across the heading, and the mean outward offset of the outline = Δarea / perimeter, all
    within 0.5 px), and the images differ on edges only, by the bound above.

    The silhouette counts the robot's wheels as background: the TinyRenderer draws cylinders as hulls
    with a 1 mm margin (measured: a 22 mm wheel renders ~0.7–0.9 mm wider and ~1 mm longer at each
    end), so at oblique views its wheels peek out from under the top further than the URDF's do."""
    world, surround = scene
    _random_scene(world, np.random.default_rng(1000 + seed))
    silhouette = _background(world, surround, wheels=True)
    for camera in (DVS, RGB):
        axes = _robot_axes(world, camera)
        ours, tiny = _coverage_fast(world, camera, silhouette), _coverage_tiny(world, camera, silhouette)
        assert max(ours[[0, -1], :].max(), ours[:, [0, -1]].max()) < 1e-9, "the robot must lie inside the image"
        m_ours, m_tiny = _moments(ours, axes), _moments(tiny, axes)
        perimeter = 4.0 * (m_ours[3] + m_ours[4])
        assert np.all(np.abs(m_ours[[0, 1, 3, 4]] - m_tiny[[0, 1, 3, 4]]) < EDGE_TOLERANCE_PX), (camera, m_ours, m_tiny)
        assert abs(m_ours[2] - m_tiny[2]) / perimeter < EDGE_TOLERANCE_PX
        luma = np.array(REC601_LUMA)
        fast = world.render(camera).astype(float) @ luma
        reference = render(world.client, world.camera_spec(camera), world.camera_pose(camera)).astype(float) @ luma
        assert np.abs(fast - reference).mean() < MEAN_LUMA_DIFFERENCE_LEVELS[camera], camera


SUPERSAMPLING = {DVS: 8, RGB: 4}
COVERAGE_TOLERANCE_PX = 0.05
"""Against the TinyRenderer rendered 8× (DVS) or 4× (RGB) finer and box-averaged, an estimate of
the same area coverage whose edges are quantised to 1/8 or 1/4 px: the silhouettes' centroids,
half extents and mean outline offsets agree to 0.05 px (measured: at most 0.02 px)."""


def test_coverage_agrees_with_supersampled_tinyrenderer(scene):
    """Each pixel's robot coverage is its area fraction: it matches a finely sampled TinyRenderer."""
    world, surround = scene
    _random_scene(world, np.random.default_rng(7))
    silhouette = _background(world, surround, wheels=True)
    for camera, factor in SUPERSAMPLING.items():
        axes = _robot_axes(world, camera)
        ours, fine = _coverage_fast(world, camera, silhouette), _coverage_tiny(world, camera, silhouette, factor)
        m_ours, m_fine = _moments(ours, axes), _moments(fine, axes)
        perimeter = 4.0 * (m_ours[3] + m_ours[4])
        close = np.abs(m_ours[[0, 1, 3, 4]] - m_fine[[0, 1, 3, 4]]) < COVERAGE_TOLERANCE_PX
        assert np.all(close), (camera, m_ours, m_fine)
        assert abs(m_ours[2] - m_fine[2]) / perimeter < COVERAGE_TOLERANCE_PX
        # pixel by pixel: the fine render's own quantisation (1/factor of an edge's run per pixel) and no more
        assert np.abs(ours - fine).max() <= 1.0 / factor + 0.02, camera


@pytest.fixture(scope="module")
def textured():
    """The textured robot under the DVS at the home pose, with the surround: (world, surround id)."""
    with World(WorldConfig(robot_top="textured")) as world:
        yield world, add_table_surround(world)


def _centroid(c: np.ndarray) -> np.ndarray:
    rows, cols = np.mgrid[: c.shape[0], : c.shape[1]]
    return np.array([(cols * c).sum(), (rows * c).sum()]) / c.sum()


@settings(max_examples=15, deadline=None)
@given(
    yaw=st.floats(-math.pi, math.pi),
    direction=st.floats(0.0, 2 * math.pi),
    fraction=st.floats(0.02, 1.0),
    dx=st.floats(-0.03, 0.03),
    dy=st.floats(-0.03, 0.03),
)
def test_subpixel_shift_moves_the_image_centroid_by_the_shift(textured, yaw, direction, fraction, dx, dy):
    """Moving the robot by a fraction of a pixel's footprint on its top moves the centroid of its image
    (its coverage, seen against the background) by that fraction of a pixel. Coverage is exactly
    translated; the centroid Σ k·c_k / Σ c_k of pixel samples then differs from the true one by
    ∫(round(x) − x)·c(x) dx / ∫c, at most 1/(8·L) px for an object L px wide with edges along the
    pixel grid (yaw 0), far less at other headings. Before and after: 2/(8·L), 0.01 px for the
    top's 0.12 m = 25 px width; allowed with 0.002 px for the camera's tilt from straight down."""
    world, surround = textured
    T, K = world.camera_pose(DVS), world.intrinsics(DVS)
    top = world.config.table_height_m + world.robot_top_height_m(0)
    footprint_m = (T[2, 3] - top) / K[0, 0]  # one pixel at the top's height (camera looking straight down)
    x0, y0 = 0.65 + dx, -0.03 + dy
    step = fraction * footprint_m * np.array([math.cos(direction), math.sin(direction)])
    parts = _background(world, surround, wheels=False)
    world.set_robot_pose(0, x0, y0, yaw)
    before = _coverage_fast(world, DVS, parts)
    world.set_robot_pose(0, x0 + step[0], y0 + step[1], yaw)
    after = _coverage_fast(world, DVS, parts)
    uv, _ = project_points(K, T, np.array([[x0, y0, top], [x0 + step[0], y0 + step[1], top]]))
    assert np.linalg.norm(uv[1] - uv[0]) == pytest.approx(fraction, rel=0.02)  # the step is that fraction of a pixel
    width_px = 0.12 / footprint_m
    assert np.allclose(_centroid(after) - _centroid(before), uv[1] - uv[0], atol=2.0 / (8.0 * width_px) + 0.002)


def test_pixel_values_change_continuously_with_subpixel_motion(textured):
    """Sweeping the robot over one pixel in 20 steps, no pixel's intensity jumps: each step changes a
    pixel by at most contrast × √2 × step (an edge of length ≤ √2 px moving by the step inside it),
    with the largest contrast on the top (white 1.0 against black 0.05 is 0.95 in luma). A point-
    sampling renderer changes pixels by the whole contrast at once."""
    world, _ = textured
    T, K = world.camera_pose(DVS), world.intrinsics(DVS)
    top = world.config.table_height_m + world.robot_top_height_m(0)
    footprint_m = (T[2, 3] - top) / K[0, 0]
    steps = 20
    frames = []
    for k in range(steps + 1):
        world.set_robot_pose(0, 0.65 + footprint_m * k / steps, -0.03 + 0.3 * footprint_m * k / steps, 0.3)
        frames.append(world.render_intensity(DVS))
    changes = np.abs(np.diff(np.array(frames), axis=0))
    step_px = math.hypot(1.0, 0.3) / steps
    assert changes.max() <= 1.0 * math.sqrt(2.0) * step_px + 1e-9
    assert changes.sum(axis=(1, 2)).min() > 0.5  # every step changes the image (the edges move)
    assert np.abs(frames[-1] - frames[0]).max() > 0.3  # and over the pixel the changes add up


def _hull_area(points: np.ndarray) -> float:
    """Area of the convex hull of 2-D ``points`` (monotone chain, then the shoelace formula)."""
    pts = sorted(map(tuple, points))

    def half(seq):
        out = []
        for q in seq:
            while (
                len(out) >= 2
                and ((out[-1][0] - out[-2][0]) * (q[1] - out[-2][1]) - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0]))
                <= 0
            ):
                out.pop()
            out.append(q)
        return out[:-1]

    hull = np.array(half(pts) + half(pts[::-1]))
    return 0.5 * abs(np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1]))


@pytest.mark.parametrize("camera", assets.CAMERA_FRAMES)
def test_a_square_lands_where_project_points_puts_it_with_its_exact_area(camera):
    """A thin red square on the table: the sum of its coverage is the area of its projected outline
    (to 1e-9: coverage is exact), and its image's centroid is the projection of its centre, to the
    1/(8·L) px by which pixel samples can place the centroid of an object L px wide."""
    rng = np.random.default_rng(3)
    thick = 1e-5  # m: its sides add ~1e-5 of its area at these view angles (the outline counts them)
    with World(WorldConfig(robot_poses=())) as world:
        T, K = world.camera_pose(camera), world.intrinsics(camera)
        c = world.client
        for _ in range(4):
            x, y, half = 0.65 + rng.uniform(-0.1, 0.1), -0.03 + rng.uniform(-0.1, 0.1), rng.uniform(0.015, 0.03)
            z = world.config.table_height_m + 0.001
            shape = p.createVisualShape(
                p.GEOM_BOX, halfExtents=[half, half, thick / 2], rgbaColor=[1, 0, 0, 1], physicsClientId=c
            )
            body = p.createMultiBody(0, -1, shape, [x, y, z - thick / 2], physicsClientId=c)
            world.refresh_render_scene()  # a new body may reuse a removed one's id
            green = world._fast.render_float(world.camera_spec(camera), T)[:, :, 1]
            p.removeBody(body, physicsClientId=c)
            coverage = 1.0 - green / 0.5  # the table's green is 0.5, the square's 0
            corners = np.array(
                [[x + sx * half, y + sy * half, z - dz] for sx in (-1, 1) for sy in (-1, 1) for dz in (0.0, thick)]
            )
            uv, _ = project_points(K, T, corners)
            centre, _ = project_points(K, T, np.array([[x, y, z]]))
            side_px = 2 * half * K[0, 0] / (T[2, 3] - z)
            assert coverage.sum() == pytest.approx(_hull_area(uv), rel=1e-9)
            assert np.allclose(_centroid(coverage), centre[0], atol=1.0 / (8.0 * side_px) + 0.001)


def test_unknown_renderer_and_bad_parameters_are_refused_by_name():
    with pytest.raises(ValueError, match=r"WorldConfig\.renderer must be one of \('fast', 'pybullet'\), got 'opengl'"):
        WorldConfig(renderer="opengl")
    with pytest.raises(ValueError, match=r"Scenario\.renderer must be one of \('fast', 'pybullet'\)"):
        dataclasses.replace(builtin("sudden-start"), renderer="tiny")
    assert RENDERERS == ("fast", "pybullet") and WorldConfig().renderer == "fast"
    with pytest.raises(ValueError, match=r"RasterConfig\.facet_tolerance_m must be in \[1e-7, 1e-2\] m, got 0"):
        RasterConfig(facet_tolerance_m=0)
    with pytest.raises(ValueError, match=r"RasterConfig\.background_rgb must be 3 values in \[0, 1\]"):
        RasterConfig(background_rgb=(1.0, 2.0, 0.0))
    with World(WorldConfig(robot_poses=())) as world:
        T = world.camera_pose(DVS)
        T[0, 3] = math.nan
        with pytest.raises(ValueError, match="T_world_camera must be a finite 4×4"):
            world._fast.render_rgb(world.camera_spec(DVS), T)
        with pytest.raises(ValueError, match="T_world_camera must be a finite 4×4"):
            world._fast.render_float(world.camera_spec(DVS), np.eye(3))


def test_render_intensity_is_rec601_luma_in_both_renderers(textured):
    """pybullet: exactly ``evservo.sensor.rgb_to_intensity`` of its render; fast: the same weights on its
    unquantised colour image, and its 8-bit image is that image truncated as the TinyRenderer does."""
    world, _ = textured
    world.set_robot_pose(0, 0.66, -0.02, 0.5)
    fast_rgb = world._fast.render_float(world.camera_spec(DVS), world.camera_pose(DVS))
    assert np.allclose(world.render_intensity(DVS), fast_rgb @ np.array(REC601_LUMA), atol=1e-12)
    assert np.array_equal(world.render(DVS), np.floor(fast_rgb * 255.0 + 1e-6).astype(np.uint8))
    probe = np.arange(256 * 3, dtype=np.uint8).reshape(16, 16, 3)
    assert np.allclose(rgb_to_intensity(probe), probe @ (np.array(REC601_LUMA) / 255.0), atol=1e-12)
    with World(WorldConfig(renderer="pybullet")) as reference:
        reference.set_robot_pose(0, 0.66, -0.02, 0.5)
        assert np.array_equal(reference.render_intensity(RGB), rgb_to_intensity(reference.render(RGB)))
        assert reference.render(DVS).dtype == np.uint8


def test_bodies_added_or_removed_after_the_world_are_picked_up():
    """The surround (added by scene set-up after the world is built) and any body created later are
    drawn at the next render; a removed body is gone."""
    with World(WorldConfig(robot_poses=())) as world:
        world.set_joint_positions(np.asarray(world.config.home_q_rad) + np.radians([-35.0, 0, 0, 0, 0, 0, 0]))
        edge_in_view = np.unique(world.render(DVS).reshape(-1, 3), axis=0)
        assert len(edge_in_view) > 1  # the camera looks past the table's edge: white beyond it
        add_table_surround(world)
        assert np.unique(world.render(DVS).reshape(-1, 3), axis=0).tolist() == [[127, 127, 127]]
        T = world.camera_pose(DVS)
        shape = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[0.05, 0.05, 0.01], rgbaColor=[0, 0, 1, 1], physicsClientId=world.client
        )
        below = T[:3, 3] + T[:3, 2] * (T[2, 3] - 0.01) / -T[2, 2]  # on the optical axis, on the table
        body = p.createMultiBody(0, -1, shape, below.tolist(), physicsClientId=world.client)
        assert world.render(DVS)[64, 64].tolist() == [0, 0, 255]
        p.removeBody(body, physicsClientId=world.client)
        assert world.render(DVS)[64, 64].tolist() == [127, 127, 127]


FRAMES_URDF = """<?xml version="1.0"?>
<robot name="frames">
  <link name="base">
    <inertial><origin xyz="0.03 -0.02 0.05" rpy="0.3 -0.2 0.9"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0.05 0 0.02" rpy="0 0 0.3"/><geometry><box size="0.1 0.06 0.04"/></geometry>
      <material name="red"><color rgba="1 0 0 1"/></material></visual>
  </link>
  <link name="arm">
    <inertial><origin xyz="-0.02 0.04 0.01" rpy="-0.4 0.1 0.2"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0.08 0 0" rpy="0 0 0"/><geometry><box size="0.12 0.03 0.02"/></geometry>
      <material name="green"><color rgba="0 1 0 1"/></material></visual>
  </link>
  <joint name="turn" type="revolute"><parent link="base"/><child link="arm"/><origin xyz="0.1 0 0.05" rpy="0 0 0.4"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <link name="tip">
    <inertial><origin xyz="0.01 0.01 -0.03" rpy="0.5 0.5 0"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0.02 0.01 0" rpy="0 0 0.2"/><geometry><box size="0.04 0.04 0.03"/></geometry>
      <material name="blue"><color rgba="0 0 1 1"/></material></visual>
  </link>
  <joint name="fixed" type="fixed"><parent link="arm"/><child link="tip"/>
    <origin xyz="0.14 0 0.01" rpy="0 0 -0.6"/></joint>
</robot>
"""


def test_link_frames_agree_with_tinyrenderer_for_offset_turned_inertial_frames(tmp_path):
    """Base, moving child and fixed grandchild links whose inertial frames are offset and turned: each
    link's box lands where the TinyRenderer draws it (centroid of each colour within 0.25 px; a
    visual placed in the inertial instead of the link frame would be centimetres, tens of px, off)."""
    urdf = tmp_path / "frames.urdf"
    urdf.write_text(FRAMES_URDF)
    with World(WorldConfig(robot_poses=())) as world:
        c = world.client
        body = p.loadURDF(
            str(urdf),
            [0.55, -0.08, 0.002],
            p.getQuaternionFromEuler([0.0, 0.0, 0.7]),
            useFixedBase=True,
            physicsClientId=c,
        )
        p.resetJointState(body, 0, 0.8, physicsClientId=c)
        for camera in assets.CAMERA_FRAMES:
            fast = world._fast.render_float(world.camera_spec(camera), world.camera_pose(camera))
            tiny = render(c, world.camera_spec(camera), world.camera_pose(camera))
            total = 3.0 - 2.0 * fast.sum(axis=2)  # R + G + B = 1.5 − 0.5·c over the 0.5 grey table
            for channel in range(3):
                ours = fast[:, :, channel] - 0.5 * (1.0 - total)  # this colour's coverage
                mask = (tiny[:, :, channel] > 200) & (np.delete(tiny, channel, axis=2) < 60).all(axis=2)
                assert mask.sum() > 50, (camera, channel)
                assert np.allclose(_centroid(ours), _centroid(mask.astype(float)), atol=0.25), (camera, channel)


def test_the_arm_seen_from_the_side_agrees_with_tinyrenderer():
    """The PA10's child links (inertial frames offset along z by up to 0.26 m) from 1.8 m to its side:
    the darkness-weighted centroid of the image agrees within 0.3 px, and the images differ by less
    than 1.5 levels on average (edges only; the TinyRenderer's cylinders are ~1 mm fatter, 0.2 px here)."""
    with World(WorldConfig(robot_poses=())) as world:
        T = np.eye(4)
        T[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # x right = +x, z ahead = +y
        T[:3, 3] = [0.35, -1.8, 0.75]
        spec = world.camera_spec(RGB)
        fast, tiny = world._fast.render_rgb(spec, T), render(world.client, spec, T)
        luma = np.array(REC601_LUMA)
        above_table = slice(0, 200)  # rows: the table's top shows below row 212
        dark_fast = 255.0 - fast[above_table].astype(float) @ luma
        dark_tiny = 255.0 - tiny[above_table].astype(float) @ luma
        assert dark_tiny.sum() > 1e5  # the arm is in view
        assert np.allclose(_centroid(dark_fast), _centroid(dark_tiny), atol=0.3)
        assert np.abs(dark_fast - dark_tiny).mean() < 1.5


def test_a_face_of_many_parts_is_the_same_drawn_by_its_seams_or_part_by_part(textured):
    """The textured top drawn from its parts' weighted boundary segments (shared edges cancelled)
    equals the top drawn part by part, to rounding: the cancellation drops nothing that shows."""
    world, _ = textured
    rng = np.random.default_rng(5)
    renderer = world._fast
    for _ in range(3):
        world.set_robot_pose(0, 0.65 + rng.uniform(-0.08, 0.08), -0.03 + rng.uniform(-0.08, 0.08), rng.uniform(-3, 3))
        for camera in assets.CAMERA_FRAMES:
            spec, T = world.camera_spec(camera), world.camera_pose(camera)
            by_seams = renderer.render_float(spec, T)
            arrays = renderer.scene().arrays
            assert arrays.face_segs[:, 1].max() > 50  # the top's face has its seams
            counts = arrays.face_segs[:, 1].copy()
            arrays.face_segs[:, 1] = 0  # no seams: every part on its own
            try:
                by_parts = renderer.render_float(spec, T)
            finally:
                arrays.face_segs[:, 1] = counts
            assert np.abs(by_seams - by_parts).max() < 1e-12
