"""Helpers of the fast renderer's tests: silhouettes by re-colouring the background, their moments."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from evservo.world import assets
from evservo.world.cameras import CameraSpec, project_points, render
from evservo.world.sim import World

GREYS = (0.5, 0.2)
"""The table and surround are re-coloured to these greys to tell the robot from its background."""
DVS, RGB = assets.DVS_FRAME, assets.RGB_FRAME


def recolour(world: World, parts, grey: float) -> None:
    """Give every visual shape of each (body, link) in ``parts`` the colour ``grey``."""
    for body, link in parts:
        p.changeVisualShape(body, link, rgbaColor=[grey, grey, grey, 1.0], physicsClientId=world.client)
    world.refresh_render_scene()


def background(world: World, surround: int, wheels: bool) -> list:
    """(body, link) pairs that count as background: table and surround, and the robot's wheels when
    ``wheels`` (the TinyRenderer draws cylinders ~1 mm too large, see test_agrees_with_tinyrenderer)."""
    parts = [(world.table_id, -1), (surround, -1)]
    if wheels:
        robot = world.robot_ids[0]
        parts += [(robot, link) for link in range(p.getNumJoints(robot, physicsClientId=world.client))]
    return parts


def coverage_fast(world: World, camera: str, parts) -> np.ndarray:
    """Per pixel, the fraction of it the robot covers, from two fast float renders with the background
    at two greys: I = robot + (1 − c)·grey, exactly, so c = 1 − ΔI / Δgrey."""
    images = []
    for grey in GREYS:
        recolour(world, parts, grey)
        images.append(world.render_intensity(camera))
    recolour(world, parts, GREYS[0])
    return 1.0 - (images[0] - images[1]) / (GREYS[0] - GREYS[1])


def coverage_tiny(world: World, camera: str, parts, factor: int = 1) -> np.ndarray:
    """The TinyRenderer's robot mask (pixels that keep their colour when the background changes),
    rendered ``factor`` times finer and averaged over each pixel's ``factor`` × ``factor`` samples."""
    spec, T = world.camera_spec(camera), world.camera_pose(camera)
    fine = CameraSpec(spec.width * factor, spec.height * factor, spec.fov_deg, spec.near_m, spec.far_m)
    images = []
    for grey in GREYS:
        recolour(world, parts, grey)
        images.append(render(world.client, fine, T))
    recolour(world, parts, GREYS[0])
    mask = np.all(images[0] == images[1], axis=2).astype(float)
    return mask.reshape(spec.height, factor, spec.width, factor).mean(axis=(1, 3))


def moments(c: np.ndarray, axes) -> np.ndarray:
    """(centroid u, v, area, half extent along each of ``axes``) of coverage map ``c`` in pixels; the
    half extent is √(3·variance), the half length of a uniform bar with that spread."""
    rows, cols = np.mgrid[: c.shape[0], : c.shape[1]]
    area = c.sum()
    centre = np.array([(cols * c).sum(), (rows * c).sum()]) / area
    offsets = np.stack([cols - centre[0], rows - centre[1]], axis=-1)
    halves = [math.sqrt(3.0 * (c * (offsets @ a) ** 2).sum() / area) for a in axes]
    return np.array([*centre, area, *halves])


def robot_axes(world: World, camera: str) -> list[np.ndarray]:
    """Image directions (unit) of the robot's heading and of its left, at its top's height."""
    x, y, yaw = world.robot_pose(0)
    top = world.config.table_height_m + world.robot_top_height_m(0)
    pts = np.array([[x, y, top], [x + 0.01 * math.cos(yaw), y + 0.01 * math.sin(yaw), top]])
    uv, _ = project_points(world.intrinsics(camera), world.camera_pose(camera), pts)
    ahead = (uv[1] - uv[0]) / np.linalg.norm(uv[1] - uv[0])
    return [ahead, np.array([-ahead[1], ahead[0]])]


def random_scene(world: World, rng: np.random.Generator) -> None:
    """The arm within 2° per joint of home, the robot within 4 cm of the cameras' common view centre, any heading."""
    world.set_joint_positions(np.asarray(world.config.home_q_rad) + np.radians(rng.uniform(-2.0, 2.0, 7)))
    centre = np.mean([world.camera_pose(c)[:2, 3] for c in (DVS, RGB)], axis=0)
    x, y = centre + rng.uniform(-0.04, 0.04, 2)
    world.set_robot_pose(0, float(x), float(y), float(rng.uniform(-math.pi, math.pi)))


def centroid(c: np.ndarray) -> np.ndarray:
    """(u, v) in pixels of the coverage (or weight) map ``c``."""
    rows, cols = np.mgrid[: c.shape[0], : c.shape[1]]
    return np.array([(cols * c).sum(), (rows * c).sum()]) / c.sum()
