"""A grey surround that hides the table's edge from the hand cameras.

World frame, z up, metres (docs/conventions.md).
"""

from __future__ import annotations

import pybullet as p

from . import assets
from .sim import World

SURROUND_SIZE_M = 4.0
TABLE_GREY_RGBA = (0.5, 0.5, 0.5, 1.0)
"""The table top's colour in assets/urdf/table.urdf; the surround must render identically."""


def add_table_surround(world: World) -> int:
    """A visual-only, mid-grey plane just under the table top, SURROUND_SIZE_M wide, so that the
    hand cameras (0.68 m wide views over a 1.2 × 1.0 m table) never see the table's edge: under the
    flat lighting it renders exactly like the table, and the robots stay on the real table. Returns
    its pybullet body id. (The table itself is the world's; this only widens what the cameras see.)"""
    c = world.client
    half = SURROUND_SIZE_M / 2
    shape = p.createVisualShape(
        p.GEOM_BOX, halfExtents=[half, half, 0.001], rgbaColor=TABLE_GREY_RGBA, physicsClientId=c
    )
    cx, cy = assets.TABLE_CENTER_XY_M
    return p.createMultiBody(
        baseMass=0, baseVisualShapeIndex=shape, basePosition=[cx, cy, assets.TABLE_TOP_Z_M - 0.002], physicsClientId=c
    )
