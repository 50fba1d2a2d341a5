"""Images shared by the world's renderers and the DVS model: colour renders → linear intensity."""

from __future__ import annotations

import numpy as np

RGB_LUMA_WEIGHTS = np.array([0.299, 0.587, 0.114])
"""Rec. 601 luma weights of (R, G, B): the intensity the DVS model sees of a colour render."""


def rgb_to_intensity(rgb_uint8: np.ndarray) -> np.ndarray:
    """An RGB(A) uint8 render ``(height, width, 3|4)`` → a float64 image in 0..1 (Rec. 601 luma).

    Luma of the encoded values, as v2e feeds its emulator; alpha is ignored.
    """
    rgb = np.asarray(rgb_uint8)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] not in (3, 4):
        raise ValueError(
            f"rgb_uint8 must be a uint8 array of shape (height, width, 3 or 4), got {rgb.dtype} {rgb.shape}"
        )
    return rgb[..., :3] @ (RGB_LUMA_WEIGHTS / 255.0)
