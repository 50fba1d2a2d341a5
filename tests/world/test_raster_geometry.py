"""The fast renderer (evservo.world.raster) against geometry: sub-pixel motion, the pixel convention,
exact coverage, its outputs, bodies coming and going, and its refusals."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pybullet as p
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from raster_util import DVS, RGB, background, centroid, coverage_fast

from evservo.images import rgb_to_intensity
from evservo.loop import builtin
from evservo.world import assets
from evservo.world.cameras import project_points
from evservo.world.raster import REC601_LUMA, RENDERERS, RasterConfig
from evservo.world.sim import World, WorldConfig
from evservo.world.surround import add_table_surround


@pytest.fixture(scope="module")
def textured():
    """The textured robot under the DVS at the home pose, with the surround: (world, surround id)."""
    with World(WorldConfig(robot_top="textured")) as world:
        yield world, add_table_surround(world)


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
    parts = background(world, surround, wheels=False)
    world.set_robot_pose(0, x0, y0, yaw)
    before = coverage_fast(world, DVS, parts)
    world.set_robot_pose(0, x0 + step[0], y0 + step[1], yaw)
    after = coverage_fast(world, DVS, parts)
    uv, _ = project_points(K, T, np.array([[x0, y0, top], [x0 + step[0], y0 + step[1], top]]))
    assert np.linalg.norm(uv[1] - uv[0]) == pytest.approx(fraction, rel=0.02)  # the step is that fraction of a pixel
    width_px = 0.12 / footprint_m
    assert np.allclose(centroid(after) - centroid(before), uv[1] - uv[0], atol=2.0 / (8.0 * width_px) + 0.002)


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
            green = world.fast_renderer.render_float(world.camera_spec(camera), T)[:, :, 1]
            p.removeBody(body, physicsClientId=c)
            coverage = 1.0 - green / 0.5  # the table's green is 0.5, the square's 0
            corners = np.array(
                [[x + sx * half, y + sy * half, z - dz] for sx in (-1, 1) for sy in (-1, 1) for dz in (0.0, thick)]
            )
            uv, _ = project_points(K, T, corners)
            centre, _ = project_points(K, T, np.array([[x, y, z]]))
            side_px = 2 * half * K[0, 0] / (T[2, 3] - z)
            assert coverage.sum() == pytest.approx(_hull_area(uv), rel=1e-9)
            assert np.allclose(centroid(coverage), centre[0], atol=1.0 / (8.0 * side_px) + 0.001)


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
            world.fast_renderer.render_rgb(world.camera_spec(DVS), T)
        with pytest.raises(ValueError, match="T_world_camera must be a finite 4×4"):
            world.fast_renderer.render_float(world.camera_spec(DVS), np.eye(3))


def test_render_intensity_is_rec601_luma_in_both_renderers(textured):
    """pybullet: exactly ``evservo.sensor.rgb_to_intensity`` of its render; fast: the same weights on its
    unquantised colour image, and its 8-bit image is that image truncated as the TinyRenderer does."""
    world, _ = textured
    world.set_robot_pose(0, 0.66, -0.02, 0.5)
    fast_rgb = world.fast_renderer.render_float(world.camera_spec(DVS), world.camera_pose(DVS))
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


def test_a_face_of_many_parts_is_the_same_drawn_by_its_seams_or_part_by_part(textured):
    """The textured top drawn from its parts' weighted boundary segments (shared edges cancelled)
    equals the top drawn part by part, to rounding: the cancellation drops nothing that shows."""
    world, _ = textured
    rng = np.random.default_rng(5)
    renderer = world.fast_renderer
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
