"""Where the robot descriptions live, and the facts about them other modules rely on.

The URDFs in ``assets/urdf/`` (PA10-7C, mobile robot, table) are loaded by pybullet
(physics, rendering), pinocchio (kinematics) and yourdfpy/viser (3D view) from the same
files. They are generated once by ``assets/urdf/make_urdf.py`` and committed.
Set ``EVSERVO_ASSETS_DIR`` to load them from another directory.

Layout of the scene (world frame, z up, metres): the PA10's base is fixed at the origin,
bolted at the edge of the table, whose top is the plane z = ``TABLE_TOP_Z_M`` (0) and whose
centre is at ``TABLE_CENTER_XY_M``. At :data:`PA10_HOME_Q` both hand cameras look straight
down at the table from 0.6 m, centred over (0.65, 0) with image "up" pointing away from the
arm (+x world) and image "right" towards −y world.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

ASSETS_ENV = "EVSERVO_ASSETS_DIR"
DEFAULT_ASSETS_DIR = Path(__file__).resolve().parents[2] / "assets" / "urdf"

PA10_URDF = "pa10.urdf"
MOBILE_ROBOT_URDF = "mobile_robot.urdf"
MOBILE_ROBOT_TEXTURED_URDF = "mobile_robot_textured.urdf"
TABLE_URDF = "table.urdf"

ROBOT_TOP_URDFS = {"two_tone": MOBILE_ROBOT_URDF, "textured": MOBILE_ROBOT_TEXTURED_URDF}
"""The mobile robot's top, by name → its URDF. ``two_tone``: front half white, back half black
(0.09 m each): a pixel's first transition needs 0.09 m of travel. ``textured``: a white line at
the front edge and a black line at the mid-line, 5 mm wide, on dark-grey and white fillers
(``assets/urdf/make_urdf.py: textured_top_boxes``): band transitions after 5 mm of travel."""
ROBOT_TOPS = tuple(ROBOT_TOP_URDFS)

ARM_JOINT_NAMES = ("j1", "j2", "j3", "j4", "j5", "j6", "j7")
"""The PA10's S1, S2, S3, E1, E2, W1, W2, in that order (all revolute about their z)."""

FLANGE_FRAME = "flange"
DVS_FRAME = "dvs_optical"
RGB_FRAME = "rgb_optical"
CAMERA_FRAMES = (DVS_FRAME, RGB_FRAME)
"""The two hand cameras' optical frames (OpenCV axes), fixed to the flange 6 cm apart."""

TABLE_TOP_Z_M = 0.0
TABLE_CENTER_XY_M = (0.6, 0.0)
TABLE_SIZE_XY_M = (1.2, 1.0)

HOME_CAMERA_HEIGHT_M = 0.6
PA10_HOME_Q = np.radians([0.0, 19.4869, 0.0, 69.2780, 0.0, 91.2350, -90.0])
"""Home joint positions (rad): the camera pair centred 0.6 m over (0.65, 0, 0), optical axes
straight down. Solved once by least squares on the URDF's kinematics; S2 = 19.5°, E1 = 69.3°,
W1 = 91.2° keep clear of the S1/S3, elbow and wrist alignments. Read-only."""
PA10_HOME_Q.setflags(write=False)


def assets_dir() -> Path:
    """The directory the URDFs are read from: ``$EVSERVO_ASSETS_DIR`` or the checkout's ``assets/urdf``."""
    env = os.environ.get(ASSETS_ENV)
    return Path(env) if env else DEFAULT_ASSETS_DIR


def urdf_path(name: str, directory: Path | str | None = None) -> Path:
    """Absolute path of URDF ``name`` (e.g. ``"pa10.urdf"``) in ``directory`` (default :func:`assets_dir`).

    Raises ``FileNotFoundError`` naming the missing file and how to get it back.
    """
    folder = Path(directory) if directory is not None else assets_dir()
    path = (folder / name).resolve()
    if not path.is_file():
        raise FileNotFoundError(
            f"robot description {name!r} not found at {path}. The URDFs live in assets/urdf/ of the "
            f"evservo checkout: restore them with `git checkout assets/urdf` or regenerate them with "
            f"`python assets/urdf/make_urdf.py`, or point ${ASSETS_ENV} at a directory that holds them."
        )
    return path


def pa10_urdf() -> Path:
    """Path of the PA10-7C URDF (7 revolute joints j1..j7, frames flange, dvs_optical, rgb_optical)."""
    return urdf_path(PA10_URDF)


def mobile_robot_urdf() -> Path:
    """Path of the mobile robot URDF (origin on the ground under its centre, x = heading)."""
    return urdf_path(MOBILE_ROBOT_URDF)


def mobile_robot_top_urdf(robot_top: str) -> Path:
    """Path of the mobile robot URDF with top ``robot_top`` (one of :data:`ROBOT_TOPS`)."""
    if robot_top not in ROBOT_TOP_URDFS:
        raise ValueError(f"robot_top must be one of {ROBOT_TOPS}, got {robot_top!r}")
    return urdf_path(ROBOT_TOP_URDFS[robot_top])


def table_urdf() -> Path:
    """Path of the table URDF (origin at the centre of the top surface)."""
    return urdf_path(TABLE_URDF)
