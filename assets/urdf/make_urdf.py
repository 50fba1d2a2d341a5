#!/usr/bin/env python3
"""Generate pa10.urdf, mobile_robot.urdf, mobile_robot_textured.urdf and table.urdf (run once; the
outputs are committed).

    python assets/urdf/make_urdf.py          # rewrites the four files next to this script

Everything is built from simple primitives (boxes, cylinders, spheres). Inertias are the
composite of each link's primitives, mass split by volume, about the link's centre of mass.

PA10-7C (Mitsubishi Heavy Industries), standard DH, a = 0 for every joint:
    d = [0.315, 0, 0.45, 0, 0.5, 0, 0.08] m,  alpha = [-90, 90, -90, 90, -90, 90, 0] deg.
DH frame i-1 -> i is Rz(q_i) Tz(d_i) Rx(alpha_i). In the URDF, joint j(i+1)'s origin is
Tz(d_i) Rx(alpha_i) in link i, so link i's frame is DH frame i-1 turned by q_i, and q = 0 is
the arm standing straight up (flange at z = 1.345 m).
Joint names j1..j7 are the PA10's S1, S2, S3, E1, E2, W1, W2 in that order.
Limits (deg): S1 ±177, S2 ±91, S3 ±174, E1 ±137, E2 ±255, W1 ±165, W2 ±360.
Speed limits: S1, S2 1 rad/s (57 deg/s); S3, E1 2 rad/s (114 deg/s); E2, W1, W2 2π rad/s
(360 deg/s). Source: the PA10-7C data sheet figures as quoted in evservo issue 3
(not re-checked against MHI's primary document here).
Masses sum to ~35 kg (PA10-7C catalogue mass), split over the links by their size.

Two camera frames hang under the flange, side by side along the flange x axis, 6 cm apart:
``dvs_optical`` (DVS128 with its 4.5 mm lens) at x = +0.03 m and ``rgb_optical`` (the
conventional camera) at x = -0.03 m, both 0.07 m out along the flange z axis, with the
flange's orientation: OpenCV axes, z forward (out of the flange), x right, y down.
The camera bodies end at the optical frames' z = 0 plane, behind any near clipping plane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

# Colours (rgba). PA10: white links, blue-grey joint housings.
WHITE_LINK = (0.92, 0.92, 0.92, 1.0)
BLUE_GREY = (0.36, 0.44, 0.56, 1.0)
DARK = (0.15, 0.15, 0.17, 1.0)
CAMERA_BLACK = (0.08, 0.08, 0.08, 1.0)
TOP_WHITE = (1.0, 1.0, 1.0, 1.0)
TOP_BLACK = (0.05, 0.05, 0.05, 1.0)
TABLE_GREY = (0.5, 0.5, 0.5, 1.0)
LEG_GREY = (0.3, 0.3, 0.3, 1.0)


@dataclass(frozen=True)
class Shape:
    """A primitive in a link: kind 'box' (dims = sx, sy, sz), 'cylinder' (r, length along its z),
    'sphere' (r,); placed at xyz with rpy (rad) in the link frame."""

    kind: str
    dims: tuple
    xyz: tuple = (0.0, 0.0, 0.0)
    rpy: tuple = (0.0, 0.0, 0.0)
    rgba: tuple = WHITE_LINK

    def volume(self) -> float:
        if self.kind == "box":
            return float(np.prod(self.dims))
        if self.kind == "cylinder":
            r, length = self.dims
            return math.pi * r * r * length
        return 4.0 / 3.0 * math.pi * self.dims[0] ** 3

    def inertia_own(self, m: float) -> np.ndarray:
        if self.kind == "box":
            x, y, z = self.dims
            return m / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])
        if self.kind == "cylinder":
            r, length = self.dims
            side = m * (3 * r * r + length * length) / 12.0
            return np.diag([side, side, m * r * r / 2.0])
        return np.eye(3) * 0.4 * m * self.dims[0] ** 2

    def geometry_xml(self) -> str:
        if self.kind == "box":
            return '<box size="{} {} {}"/>'.format(*map(_f, self.dims))
        if self.kind == "cylinder":
            return f'<cylinder radius="{_f(self.dims[0])}" length="{_f(self.dims[1])}"/>'
        return f'<sphere radius="{_f(self.dims[0])}"/>'


def _f(v: float) -> str:
    s = f"{v:.9f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _rpy_matrix(rpy) -> np.ndarray:
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _composite_inertia(shapes: list[Shape], mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass and inertia about it (link frame) of solid shapes sharing ``mass`` by volume."""
    vols = np.array([s.volume() for s in shapes])
    masses = mass * vols / vols.sum()
    com = sum(m * np.array(s.xyz) for m, s in zip(masses, shapes)) / mass
    inertia = np.zeros((3, 3))
    for m, s in zip(masses, shapes):
        rot = _rpy_matrix(s.rpy)
        d = np.array(s.xyz) - com
        inertia += rot @ s.inertia_own(m) @ rot.T + m * (d @ d * np.eye(3) - np.outer(d, d))
    return com, inertia


def link_xml(name: str, shapes: list[Shape], mass: float, collide: bool = True) -> str:
    com, inertia = _composite_inertia(shapes, mass)
    out = [f'  <link name="{name}">']
    out.append("    <inertial>")
    out.append(f'      <origin xyz="{_f(com[0])} {_f(com[1])} {_f(com[2])}" rpy="0 0 0"/>')
    out.append(f'      <mass value="{_f(mass)}"/>')
    i = inertia
    out.append(
        f'      <inertia ixx="{_f(i[0, 0])}" ixy="{_f(i[0, 1])}" ixz="{_f(i[0, 2])}" '
        f'iyy="{_f(i[1, 1])}" iyz="{_f(i[1, 2])}" izz="{_f(i[2, 2])}"/>'
    )
    out.append("    </inertial>")
    for k, s in enumerate(shapes):
        origin = f'<origin xyz="{" ".join(map(_f, s.xyz))}" rpy="{" ".join(map(_f, s.rpy))}"/>'
        out.append("    <visual>")
        out.append(f"      {origin}")
        out.append(f"      <geometry>{s.geometry_xml()}</geometry>")
        out.append(f'      <material name="{name}_m{k}"><color rgba="{" ".join(map(_f, s.rgba))}"/></material>')
        out.append("    </visual>")
        if collide:
            out.append(f"    <collision>{origin}<geometry>{s.geometry_xml()}</geometry></collision>")
    out.append("  </link>")
    return "\n".join(out)


def joint_xml(
    name, kind, parent, child, xyz=(0, 0, 0), rpy=(0, 0, 0), lower=None, upper=None, velocity=None, effort=None
) -> str:
    out = [f'  <joint name="{name}" type="{kind}">']
    out.append(f'    <parent link="{parent}"/>')
    out.append(f'    <child link="{child}"/>')
    out.append(f'    <origin xyz="{" ".join(map(_f, xyz))}" rpy="{" ".join(map(_f, rpy))}"/>')
    if kind == "revolute":
        out.append('    <axis xyz="0 0 1"/>')
        out.append(
            f'    <limit lower="{_f(lower)}" upper="{_f(upper)}" velocity="{_f(velocity)}" effort="{_f(effort)}"/>'
        )
    out.append("  </joint>")
    return "\n".join(out)


# --- PA10-7C ------------------------------------------------------------------------------
DH_D = (0.315, 0.0, 0.45, 0.0, 0.5, 0.0, 0.08)
DH_ALPHA_DEG = (-90.0, 90.0, -90.0, 90.0, -90.0, 90.0, 0.0)
LIMITS_DEG = (177.0, 91.0, 174.0, 137.0, 255.0, 165.0, 360.0)
VELOCITY_RAD_S = (1.0, 1.0, 2.0, 2.0, 2 * math.pi, 2 * math.pi, 2 * math.pi)
EFFORT_NM = (232.0, 232.0, 100.0, 100.0, 14.5, 14.5, 14.5)  # indicative rated torques
LINK_MASS_KG = (9.0, 7.0, 5.0, 4.5, 3.0, 3.0, 1.6, 0.8)  # base, link1..link7
FLANGE_MASS_KG, DVS_MASS_KG, RGB_MASS_KG = 0.3, 0.15, 0.35
CAMERA_X_M = {"dvs": 0.03, "rgb": -0.03}
CAMERA_Z_M = 0.07  # optical centre, out along the flange z axis
HALF_PI = math.pi / 2


def _y_cyl(r, length, xyz=(0, 0, 0), rgba=BLUE_GREY):
    return Shape("cylinder", (r, length), xyz, (HALF_PI, 0, 0), rgba)


def pa10_links() -> dict[str, list[Shape]]:
    """Primitives per link, in each link's frame (z = the joint axis of that link)."""
    z = lambda r, a, b, rgba=WHITE_LINK: Shape("cylinder", (r, b - a), (0, 0, (a + b) / 2), (0, 0, 0), rgba)  # noqa
    return {
        "base_link": [z(0.10, 0.0, 0.06, BLUE_GREY)],
        # S1 column up to the S2 axis at z = 0.315
        "link1": [z(0.075, 0.06, 0.23), z(0.085, 0.23, 0.25, BLUE_GREY)],
        # S2 housing: its z axis is S2
        "link2": [z(0.085, -0.10, 0.10, BLUE_GREY)],
        # upper arm along z to the E1 axis at z = 0.45 (S3 collar at the bottom)
        "link3": [z(0.07, 0.09, 0.13, BLUE_GREY), z(0.06, 0.13, 0.38)],
        # E1 housing
        "link4": [z(0.07, -0.085, 0.085, BLUE_GREY)],
        # forearm along z to the W1 axis at z = 0.5 (E2 collar at the bottom)
        "link5": [z(0.055, 0.08, 0.12, BLUE_GREY), z(0.05, 0.12, 0.44)],
        # W1 housing
        "link6": [z(0.055, -0.065, 0.065, BLUE_GREY)],
        # W2 to the flange at z = 0.08
        "link7": [z(0.045, 0.05, 0.08, BLUE_GREY)],
    }


def camera_shapes(kind: str) -> list[Shape]:
    """Camera body and lens in its optical frame; everything at z <= 0 (behind the lens front)."""
    if kind == "dvs":  # DVS128 box with a C-mount 4.5 mm lens
        return [
            Shape("box", (0.040, 0.045, 0.035), (0, 0, -0.0425), rgba=CAMERA_BLACK),
            Shape("cylinder", (0.012, 0.025), (0, 0, -0.0125), rgba=DARK),
        ]
    return [
        Shape("box", (0.045, 0.045, 0.040), (0, 0, -0.040), rgba=CAMERA_BLACK),
        Shape("cylinder", (0.014, 0.020), (0, 0, -0.010), rgba=DARK),
    ]


def pa10_urdf() -> str:
    links = pa10_links()
    parts = [
        '<?xml version="1.0"?>',
        "<!-- generated by assets/urdf/make_urdf.py; PA10-7C, see its docstring -->",
        '<robot name="pa10">',
    ]
    names = list(links)
    for name, mass in zip(names, LINK_MASS_KG):
        parts.append(link_xml(name, links[name], mass))
    for i in range(7):
        xyz = (0, 0, DH_D[i - 1]) if i else (0, 0, 0)
        rpy = (math.radians(DH_ALPHA_DEG[i - 1]), 0, 0) if i else (0, 0, 0)
        lim = math.radians(LIMITS_DEG[i])
        parts.append(
            joint_xml(
                f"j{i + 1}", "revolute", names[i], names[i + 1], xyz, rpy, -lim, lim, VELOCITY_RAD_S[i], EFFORT_NM[i]
            )
        )
    plate = [Shape("box", (0.13, 0.06, 0.01), (0, 0, 0.005), rgba=BLUE_GREY)]
    parts.append(link_xml("flange", plate, FLANGE_MASS_KG))
    parts.append(
        joint_xml("flange_joint", "fixed", "link7", "flange", (0, 0, DH_D[6]), (math.radians(DH_ALPHA_DEG[6]), 0, 0))
    )
    for kind, mass in (("dvs", DVS_MASS_KG), ("rgb", RGB_MASS_KG)):
        parts.append(link_xml(f"{kind}_optical", camera_shapes(kind), mass))
        parts.append(
            joint_xml(f"{kind}_optical_joint", "fixed", "flange", f"{kind}_optical", (CAMERA_X_M[kind], 0, CAMERA_Z_M))
        )
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


# --- mobile robot: two-tone top, front (+x) white, back black ------------------------------
def mobile_robot_urdf() -> str:
    """Origin on the ground under the robot's centre, x forward (heading), z up. 0.18 × 0.12 × 0.06 m."""
    body = [
        Shape("box", (0.16, 0.08, 0.035), (0, 0, 0.0325), rgba=DARK),  # chassis
        Shape("box", (0.09, 0.12, 0.01), (0.045, 0, 0.055), rgba=TOP_WHITE),  # top, front half
        Shape("box", (0.09, 0.12, 0.01), (-0.045, 0, 0.055), rgba=TOP_BLACK),  # top, back half
        Shape("sphere", (0.008,), (-0.065, 0, 0.008), rgba=DARK),  # caster
    ]
    return _two_wheeled_robot_xml("mobile_robot", "<!-- generated by assets/urdf/make_urdf.py -->", body)


def _two_wheeled_robot_xml(name: str, comment: str, body: list[Shape]) -> str:
    """A mobile robot URDF: ``body`` as its base link (0.6 kg) and two fixed wheels at y = ±0.05 m."""
    parts = ['<?xml version="1.0"?>', comment, f'<robot name="{name}">', link_xml("base_link", body, 0.6)]
    for side, y in (("left", 0.05), ("right", -0.05)):
        wheel = [_y_cyl(0.022, 0.016, rgba=DARK), _y_cyl(0.010, 0.017, rgba=BLUE_GREY)]
        parts.append(link_xml(f"{side}_wheel", wheel, 0.05))
        parts.append(joint_xml(f"{side}_wheel_joint", "fixed", "base_link", f"{side}_wheel", (0, y, 0.022)))
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


# --- mobile robot, textured top: two thin lines and filler regions -----------------------
TEXTURE_LINE_M = 0.005
"""Width b of the textured top's two lines along the heading (m): about one DVS pixel at 0.54 m
(4.8 mm there). A band transition needs the robot to move b, not a 0.09 m uniform half."""
TEXTURE_COLUMNS = 12
"""The top is cut across its width into this many columns (10 mm, ~2 DVS pixels each)."""
TEXTURE_BLOCK_FRONT_M = (0.0515, 0.118)
"""Front end of the white block, ``x = a + s·y`` (m; a, s): 0.045…0.058 m across the columns."""
TEXTURE_BACK_LINE_M = (0.0, -0.091)
"""Front edge of the black back line, ``x = a + s·y``: +5…−5 mm across the columns (a slanted line,
so that its median lies on the axis while the long runs ahead of it differ per column)."""
TOP_LENGTH_M, TOP_WIDTH_M = 0.18, 0.12
TOP_DARK_GREY = (0.3, 0.3, 0.3, 1.0)


def textured_top_boxes(line_m: float = TEXTURE_LINE_M, columns: int = TEXTURE_COLUMNS):
    """The textured top as axis-aligned boxes ``(x_lo, x_hi, y_lo, y_hi, rgba)`` (m, robot frame,
    x forward; the top is 0.18 × 0.12 m centred on the origin).

    Along the heading, in each column, from the front edge (x = +0.09) back: a white line of width
    b (``line_m``), dark grey, a white block, a black line of width b (its front edge at
    :data:`TEXTURE_BACK_LINE_M`, about the mid-line), dark grey to the tail. A table pixel the
    robot passes over sees, at speed v:

    1. table → white line: its first event (ON), no transition;
    2. white line → dark grey: ON→OFF, Δt = b/v (band), at the front line;
    3. dark grey → white block: OFF→ON, Δt = 27…40 mm / v (slow);
    4. white block → black line: ON→OFF, Δt = 40…63 mm / v (slow);
    5. black line → dark grey: OFF→ON, Δt = b/v (band), at the back line, 0.09 m behind the front one;
    6. dark grey → table: ON, the same run: nothing.

    So the band (Δt ≈ b/v) holds ON→OFF at the front and OFF→ON at the back (the AVF's P1 before
    P2), and both need only b of travel; the long runs, ≥ 5.4 b and spread over several Δt bins
    by the columns, fall in the slow class and do not outnumber the band in one bin (checked in
    a forced stage 1 at 0.1 and 0.3 m/s). The bright parts (white line and block) all lie ahead
    of the back line (x ≥ −5 mm); every part differs from the mid-grey table by ≥ 0.2 in
    intensity, so the classical extractor segments the whole top.
    """
    half_l, half_w = TOP_LENGTH_M / 2, TOP_WIDTH_M / 2
    if not 0.002 <= line_m <= 0.01:
        raise ValueError(f"line_m must be in [0.002, 0.01] m (about one DVS pixel), got {line_m!r}")
    if not 2 <= columns <= 60:
        raise ValueError(f"columns must be in 2..60, got {columns!r}")
    front = half_l - line_m
    boxes = [(front, half_l, -half_w, half_w, TOP_WHITE)]
    edges = [-half_w + TOP_WIDTH_M * i / columns for i in range(columns + 1)]
    for y_lo, y_hi in zip(edges[:-1], edges[1:]):
        y = (y_lo + y_hi) / 2
        block = TEXTURE_BLOCK_FRONT_M[0] + TEXTURE_BLOCK_FRONT_M[1] * y
        line = TEXTURE_BACK_LINE_M[0] + TEXTURE_BACK_LINE_M[1] * y
        boxes += [
            (block, front, y_lo, y_hi, TOP_DARK_GREY),
            (line, block, y_lo, y_hi, TOP_WHITE),
            (line - line_m, line, y_lo, y_hi, TOP_BLACK),
            (-half_l, line - line_m, y_lo, y_hi, TOP_DARK_GREY),
        ]
    return [tuple(round(v, 9) for v in box[:4]) + (box[4],) for box in boxes]


def mobile_robot_textured_urdf() -> str:
    """The mobile robot of :func:`mobile_robot_urdf` with the top of :func:`textured_top_boxes`."""
    body = [Shape("box", (0.16, 0.08, 0.035), (0, 0, 0.0325), rgba=DARK)]  # chassis
    for x_lo, x_hi, y_lo, y_hi, rgba in textured_top_boxes():
        body.append(
            Shape("box", (x_hi - x_lo, y_hi - y_lo, 0.01), ((x_lo + x_hi) / 2, (y_lo + y_hi) / 2, 0.055), rgba=rgba)
        )
    body.append(Shape("sphere", (0.008,), (-0.065, 0, 0.008), rgba=DARK))  # caster
    return _two_wheeled_robot_xml(
        "mobile_robot_textured",
        "<!-- generated by assets/urdf/make_urdf.py; textured top, see textured_top_boxes -->",
        body,
    )


# --- table: top surface at the link origin (z = 0), 1.2 × 1.0 m, legs below ---------------
TABLE_SIZE_M = (1.2, 1.0)
TABLE_THICKNESS_M = 0.03
TABLE_LEG_M = 0.72


def table_urdf() -> str:
    sx, sy = TABLE_SIZE_M
    shapes = [Shape("box", (sx, sy, TABLE_THICKNESS_M), (0, 0, -TABLE_THICKNESS_M / 2), rgba=TABLE_GREY)]
    leg_z = -TABLE_THICKNESS_M - TABLE_LEG_M / 2
    for cx in (-1, 1):
        for cy in (-1, 1):
            shapes.append(
                Shape(
                    "box", (0.05, 0.05, TABLE_LEG_M), (cx * (sx / 2 - 0.06), cy * (sy / 2 - 0.06), leg_z), rgba=LEG_GREY
                )
            )
    parts = [
        '<?xml version="1.0"?>',
        "<!-- generated by assets/urdf/make_urdf.py -->",
        '<robot name="table">',
        link_xml("table_top", shapes, 30.0),
        "</robot>",
    ]
    return "\n".join(parts) + "\n"


def main() -> None:
    for name, text in (
        ("pa10.urdf", pa10_urdf()),
        ("mobile_robot.urdf", mobile_robot_urdf()),
        ("table.urdf", table_urdf()),
        ("mobile_robot_textured.urdf", mobile_robot_textured_urdf()),
    ):
        (HERE / name).write_text(text)
        print(f"wrote {HERE / name}")


if __name__ == "__main__":
    main()
