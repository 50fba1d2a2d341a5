"""The fast renderer's entry point: :class:`FastRenderer` and its :class:`RasterConfig`.

A :class:`FastRenderer` reads the pybullet client's scene once (:mod:`evservo.world.raster.scene`,
again when bodies are added or removed), keeps work arrays per camera, and per frame asks pybullet
where the rigid groups are, runs the frame kernels (:mod:`evservo.world.raster.kernels`) and writes
the image. What it draws and how: the package docstring, :mod:`evservo.world.raster`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...images import RGB_LUMA_WEIGHTS
from ..cameras import CameraSpec
from .kernels.finish import finish_float, finish_uint8
from .kernels.frame import NOT_FINITE, render_frame
from .layout import Intrinsics, Paint, new_buffers
from .scene.bodies import SceneDescription

REC601_LUMA = tuple(float(w) for w in RGB_LUMA_WEIGHTS)
"""Rec. 601 luma weights (R, G, B) as a tuple: :data:`evservo.images.RGB_LUMA_WEIGHTS`."""

TINY_RENDERER_BACKGROUND_RGB = (1.0, 1.0, 1.0)
"""What the TinyRenderer shows where no surface is: white (measured, 255 in every channel)."""


@dataclass(frozen=True)
class RasterConfig:
    """Parameters of the fast renderer.

    ``facet_tolerance_m``: how far a faceted cylinder or sphere may stray from the true surface
    (m). 2e-5 m is 0.012 px for the 320 × 240 camera (f = 290 px) at 0.5 m, about the nearest the
    robot's top comes to a hand camera in the closed loop (0.6 m − 0.06 m): well below 0.1 px.
    ``contact_m``: primitives that overlap by less than this (m) count as touching when their
    order is settled (facets and rounding make touching shapes overlap by ~``facet_tolerance_m``).
    ``background_rgb``: colour (0..1) where no surface is; the TinyRenderer's white by default.
    """

    facet_tolerance_m: float = 2e-5
    contact_m: float = 1e-4
    background_rgb: tuple[float, float, float] = TINY_RENDERER_BACKGROUND_RGB

    def __post_init__(self) -> None:
        if not (isinstance(self.facet_tolerance_m, (int, float)) and 1e-7 <= self.facet_tolerance_m <= 1e-2):
            raise ValueError(
                f"RasterConfig.facet_tolerance_m must be in [1e-7, 1e-2] m, got {self.facet_tolerance_m!r}"
            )
        if not (isinstance(self.contact_m, (int, float)) and 0.0 <= self.contact_m <= 1e-2):
            raise ValueError(f"RasterConfig.contact_m must be in [0, 1e-2] m, got {self.contact_m!r}")
        rgb = tuple(self.background_rgb)
        if len(rgb) != 3 or not all(isinstance(v, (int, float)) and 0.0 <= v <= 1.0 for v in rgb):
            raise ValueError(f"RasterConfig.background_rgb must be 3 values in [0, 1], got {self.background_rgb!r}")


class FastRenderer:
    """Renders pybullet ``client``'s scene for any :class:`CameraSpec` and pose (see the module docstring)."""

    def __init__(self, client: int, config: RasterConfig | None = None) -> None:
        self.client = client
        self.config = config if config is not None else RasterConfig()
        self._scene: SceneDescription | None = None
        self._per_spec: dict = {}  # (spec, channels) → (WorkBuffers, Intrinsics)
        self._paint: dict = {}  # channels → Paint of the current scene

    def refresh(self) -> None:
        """Read every body's visual shapes again at the next render."""
        self._scene = None

    def scene(self) -> SceneDescription:
        """The current scene description, read again when bodies were added or removed."""
        if self._scene is None or not self._scene.is_current():
            self._scene = SceneDescription(self.client, self.config.facet_tolerance_m, self.config.contact_m)
            arrays = self._scene.arrays
            luma = np.array(REC601_LUMA)
            background = np.array(self.config.background_rgb, dtype=np.float64)
            self._paint = {  # by channel count: RGB, and grey as Rec. 601 luma
                3: Paint(
                    np.ascontiguousarray(arrays.part_rgb),
                    np.column_stack((arrays.seg_cover, arrays.seg_rgb)),
                    background,
                ),
                1: Paint(
                    np.ascontiguousarray((arrays.part_rgb @ luma)[:, None]),
                    np.column_stack((arrays.seg_cover, arrays.seg_rgb @ luma)),
                    np.array([background @ luma]),
                ),
            }
        return self._scene

    def render_float(self, spec: CameraSpec, T_world_camera: np.ndarray, grey: bool = False) -> np.ndarray:
        """Linear intensities 0..1, no quantisation: ``(H, W)`` float64 Rec. 601 luma of the material
        colours when ``grey``, else ``(H, W, 3)`` float64 RGB; each pixel the mean over its square."""
        channels = 1 if grey else 3
        image = np.empty((spec.height, spec.width, channels))
        self._render(spec, T_world_camera, finish_float, image)
        return image[:, :, 0] if grey else image

    def render_rgb(self, spec: CameraSpec, T_world_camera: np.ndarray) -> np.ndarray:
        """RGB uint8 ``(H, W, 3)`` like :func:`evservo.world.cameras.render`: floor(255 · the float image)."""
        image = np.empty((spec.height, spec.width, 3), dtype=np.uint8)
        self._render(spec, T_world_camera, finish_uint8, image)
        return image

    def _render(self, spec: CameraSpec, T_world_camera: np.ndarray, finish, out: np.ndarray) -> None:
        T = np.asarray(T_world_camera, dtype=np.float64)
        if T.shape != (4, 4):
            raise ValueError(f"T_world_camera must be a finite 4×4 homogeneous matrix, got shape {T.shape}")
        scene = self.scene()
        channels = out.shape[2]
        if (spec, channels) not in self._per_spec:  # work arrays and intrinsics, kept per camera
            K = spec.intrinsics()
            camera = Intrinsics(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), float(spec.near_m))
            self._per_spec[(spec, channels)] = (new_buffers(spec.width, spec.height, channels), camera)
        work, camera = self._per_spec[(spec, channels)]
        contact_m = float(self.config.contact_m)
        paint = self._paint[channels]
        # field by field: numba types arrays in C, named tuples in Python (the kernels name them again)
        rest = render_frame(scene.poses(), T, contact_m, *scene.arrays, *paint, *camera, *work)
        if rest == NOT_FINITE:
            raise ValueError(f"T_world_camera must be a finite 4×4 homogeneous matrix, got {T.tolist()}")
        finish(paint.colours[rest] if rest >= 0 else paint.background, out, *work)


__all__ = ["REC601_LUMA", "TINY_RENDERER_BACKGROUND_RGB", "RasterConfig", "FastRenderer"]
