"""Classical features on rendered synthetic images: a rotated two-tone rectangle (front half
white, rear half black) on a mid-grey table, anti-aliased by 4×4 supersampling, at a known
centre and heading."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evservo.control.classical import (
    ClassicalConfig,
    classical_features,
    points_from_axis,
    rot90_px,
)

H, W = 120, 160
LENGTH_PX, WIDTH_PX = 40.0, 24.0


def render(centre, heading_rad, length=LENGTH_PX, width=WIDTH_PX, body_margin_px=0.0, noise=0.0, seed=0, front=0.95):
    """uint8 RGB image: grey 0.5 table, dark body (0.1) ``body_margin_px`` larger than the top,
    top front half ``front`` (toward the heading), rear half 0.05. Pixel centres at integers."""
    ss = 4
    offs = (np.arange(ss) + 0.5) / ss - 0.5
    ys = (np.arange(H)[:, None] + offs[None, :]).ravel()
    xs = (np.arange(W)[:, None] + offs[None, :]).ravel()
    X, Y = np.meshgrid(xs, ys)
    dx, dy = X - centre[0], Y - centre[1]
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    along, across = dx * c + dy * s, -dx * s + dy * c
    img = np.full(X.shape, 0.5)
    body = (np.abs(along) <= length / 2 + body_margin_px) & (np.abs(across) <= width / 2 + body_margin_px)
    img[body] = 0.1
    top = (np.abs(along) <= length / 2) & (np.abs(across) <= width / 2)
    img[top & (along >= 0)] = front
    img[top & (along < 0)] = 0.05
    img = img.reshape(H, ss, W, ss).mean(axis=(1, 3))
    if noise:
        img = img + np.random.default_rng(seed).normal(0, noise, img.shape)
    gray = np.clip(np.round(img * 255), 0, 255).astype(np.uint8)
    return np.repeat(gray[:, :, None], 3, axis=2)


def angle_diff(a, b):
    return abs((a - b + np.pi) % (2 * np.pi) - np.pi)


@settings(max_examples=30, deadline=None)
@given(
    cx=st.floats(40, 120),
    cy=st.floats(35, 85),
    heading=st.floats(-np.pi, np.pi),
)
def test_recovers_centre_and_heading_of_a_rendered_robot(cx, cy, heading):
    f = classical_features(render((cx, cy), heading))
    assert f is not None
    assert np.hypot(*(f.centre_px - (cx, cy))) < 1.0
    assert np.degrees(angle_diff(f.orientation_rad, heading)) < 2.0
    assert -np.pi < f.orientation_rad <= np.pi
    # area and semi-major axis of the rectangle: L·W and L/√3. A pixel counts when its
    # centre-sampled coverage passes 1/3 (threshold 0.15 of a 0.45 step), so each edge may
    # gain or lose up to half a pixel: |area − L·W| ≤ ½ px · perimeter.
    assert abs(f.area_px - LENGTH_PX * WIDTH_PX) <= 0.5 * 2 * (LENGTH_PX + WIDTH_PX)
    assert f.semi_major_px == pytest.approx(LENGTH_PX / np.sqrt(3), rel=0.03)


def test_point_order_matches_the_avf_construction():
    centre, heading = (80.3, 60.7), np.radians(30)
    f = classical_features(render(centre, heading))
    p1, p2, v1, v2 = f.points_px
    front = np.array([np.cos(heading), np.sin(heading)])
    assert (p1 - f.centre_px) @ front > 0.99 * f.semi_major_px  # P1 toward the white front
    np.testing.assert_allclose((p1 + p2) / 2, f.centre_px, atol=1e-9)
    np.testing.assert_allclose(v1 - f.centre_px, rot90_px(p1 - f.centre_px), atol=1e-9)
    np.testing.assert_allclose(v2 - f.centre_px, -rot90_px(p1 - f.centre_px), atol=1e-9)
    # R90 turns +x into +y (pixel frame, y down)
    np.testing.assert_allclose(rot90_px([1.0, 0.0]), [0.0, 1.0])
    np.testing.assert_allclose(points_from_axis([0, 0], [2, 0]), [[2, 0], [-2, 0], [0, 2], [0, -2]])


def test_half_turn_is_resolved_by_the_bright_front():
    a = classical_features(render((70, 55), 0.4))
    b = classical_features(render((70, 55), 0.4 + np.pi))
    assert np.degrees(angle_diff(b.orientation_rad - a.orientation_rad, np.pi)) < 2.0
    np.testing.assert_allclose(a.points_px[0], b.points_px[1], atol=0.5)


def test_without_a_bright_half_the_previous_heading_decides():
    img = render((70, 55), 2.5, front=0.05)  # the whole top dark: no front cue left
    near = classical_features(img, previous_orientation_rad=2.3)
    far = classical_features(img, previous_orientation_rad=2.3 - np.pi)
    assert np.degrees(angle_diff(near.orientation_rad, 2.5)) < 2.0
    assert np.degrees(angle_diff(far.orientation_rad, 2.5 - np.pi)) < 2.0


def test_dark_body_border_and_sensor_noise_keep_the_estimate():
    centre, heading = (77.4, 63.2), -1.1
    f = classical_features(render(centre, heading, body_margin_px=2.0, noise=0.03, seed=4))
    assert np.hypot(*(f.centre_px - centre)) < 1.0
    assert np.degrees(angle_diff(f.orientation_rad, heading)) < 2.0


def test_rgba_input_accepted():
    rgb = render((80, 60), 0.2)
    rgba = np.concatenate([rgb, np.full((H, W, 1), 255, np.uint8)], axis=2)
    np.testing.assert_allclose(classical_features(rgba).points_px, classical_features(rgb).points_px)


def test_empty_or_uniform_image_gives_none():
    assert classical_features(np.full((H, W, 3), 128, np.uint8)) is None
    noisy = render((80, 60), 0.0, length=0.0, width=0.0, noise=0.03, seed=1)  # table only
    assert classical_features(noisy) is None


def test_bad_input_raises():
    with pytest.raises(ValueError, match="uint8"):
        classical_features(np.zeros((10, 10, 3), np.float32))
    with pytest.raises(ValueError, match="uint8"):
        classical_features(np.zeros((10, 10), np.uint8))
    with pytest.raises(ValueError, match="threshold"):
        ClassicalConfig(threshold=1.5)
