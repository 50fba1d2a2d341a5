"""The fast renderer (evservo.world.raster) against the TinyRenderer: random views of both robot tops,
a finely sampled TinyRenderer, link frames with offset inertial frames, the arm from its side."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest
from raster_util import DVS, RGB, background, centroid, coverage_fast, coverage_tiny, moments, random_scene, robot_axes

from evservo.world import assets
from evservo.world.cameras import render
from evservo.world.raster import REC601_LUMA
from evservo.world.sim import World, WorldConfig
from evservo.world.surround import add_table_surround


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
    random_scene(world, np.random.default_rng(1000 + seed))
    silhouette = background(world, surround, wheels=True)
    for camera in (DVS, RGB):
        axes = robot_axes(world, camera)
        ours, tiny = coverage_fast(world, camera, silhouette), coverage_tiny(world, camera, silhouette)
        assert max(ours[[0, -1], :].max(), ours[:, [0, -1]].max()) < 1e-9, "the robot must lie inside the image"
        m_ours, m_tiny = moments(ours, axes), moments(tiny, axes)
        perimeter = 4.0 * (m_ours[3] + m_ours[4])
        assert np.all(np.abs(m_ours[[0, 1, 3, 4]] - m_tiny[[0, 1, 3, 4]]) < EDGE_TOLERANCE_PX), (camera, m_ours, m_tiny)
        assert abs(m_ours[2] - m_tiny[2]) / perimeter < EDGE_TOLERANCE_PX
        luma = np.array(REC601_LUMA)
        fast = world.render(camera).astype(float) @ luma
        reference = render(world.client, world.camera_spec(camera), world.camera_pose(camera)).astype(float) @ luma
        assert np.abs(fast - reference).mean() < MEAN_LUMA_DIFFERENCE_LEVELS[camera], camera


SUPERSAMPLING = {DVS: 8, RGB: 4}
COVERAGE_TOLERANCE_PX = 0.02
"""Against the TinyRenderer rendered 8× (DVS) or 4× (RGB) finer and box-averaged, an estimate of
the same area coverage whose edges are quantised to 1/8 or 1/4 px in each row: that quantisation
(1/(factor·√12) px rms per edge crossing) averages over the outline's ≥ 50 crossings to ≤ 0.01 px.
The silhouettes' centroids, half extents and mean outline offsets must agree to 0.02 px (measured
over 6 scenes: at most 0.003 px)."""


def test_coverage_agrees_with_supersampled_tinyrenderer(scene):
    """Each pixel's robot coverage is its area fraction: it matches a finely sampled TinyRenderer."""
    world, surround = scene
    random_scene(world, np.random.default_rng(7))
    silhouette = background(world, surround, wheels=True)
    for camera, factor in SUPERSAMPLING.items():
        axes = robot_axes(world, camera)
        ours, fine = coverage_fast(world, camera, silhouette), coverage_tiny(world, camera, silhouette, factor)
        m_ours, m_fine = moments(ours, axes), moments(fine, axes)
        perimeter = 4.0 * (m_ours[3] + m_ours[4])
        close = np.abs(m_ours[[0, 1, 3, 4]] - m_fine[[0, 1, 3, 4]]) < COVERAGE_TOLERANCE_PX
        assert np.all(close), (camera, m_ours, m_fine)
        assert abs(m_ours[2] - m_fine[2]) / perimeter < COVERAGE_TOLERANCE_PX
        # pixel by pixel: the fine render's own quantisation (1/factor of an edge's run per pixel) and no more
        assert np.abs(ours - fine).max() <= 1.0 / factor + 0.02, camera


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
            fast = world.fast_renderer.render_float(world.camera_spec(camera), world.camera_pose(camera))
            tiny = render(c, world.camera_spec(camera), world.camera_pose(camera))
            total = 3.0 - 2.0 * fast.sum(axis=2)  # R + G + B = 1.5 − 0.5·c over the 0.5 grey table
            for channel in range(3):
                ours = fast[:, :, channel] - 0.5 * (1.0 - total)  # this colour's coverage
                mask = (tiny[:, :, channel] > 200) & (np.delete(tiny, channel, axis=2) < 60).all(axis=2)
                assert mask.sum() > 50, (camera, channel)
                assert np.allclose(centroid(ours), centroid(mask.astype(float)), atol=0.25), (camera, channel)


def test_the_arm_seen_from_the_side_agrees_with_tinyrenderer():
    """The PA10's child links (inertial frames offset along z by up to 0.26 m) from 1.8 m to its side:
    the darkness-weighted centroid of the image agrees within 0.3 px, and the images differ by less
    than 1.5 levels on average (edges only; the TinyRenderer's cylinders are ~1 mm fatter, 0.2 px here)."""
    with World(WorldConfig(robot_poses=())) as world:
        T = np.eye(4)
        T[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # x right = +x, z ahead = +y
        T[:3, 3] = [0.35, -1.8, 0.75]
        spec = world.camera_spec(RGB)
        fast, tiny = world.fast_renderer.render_rgb(spec, T), render(world.client, spec, T)
        luma = np.array(REC601_LUMA)
        above_table = slice(0, 200)  # rows: the table's top shows below row 212
        dark_fast = 255.0 - fast[above_table].astype(float) @ luma
        dark_tiny = 255.0 - tiny[above_table].astype(float) @ luma
        assert dark_tiny.sum() > 1e5  # the arm is in view
        assert np.allclose(centroid(dark_fast), centroid(dark_tiny), atol=0.3)
        assert np.abs(dark_fast - dark_tiny).mean() < 1.5
