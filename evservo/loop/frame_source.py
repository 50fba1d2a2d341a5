"""The frame camera as a feature source of the loop: exposures → blurred frames → classical
features, each usable only from the moment its pipeline would deliver it.

Frames come from :class:`evservo.world.frame_camera.FrameExposure`; each finished frame's four points
(:func:`evservo.control.classical.classical_features`) wait in a queue until its ``ready_s`` (the
exposure midpoint plus the pipeline's delay), then become the features in use. The features'
frame-to-frame motion, less the part the camera's own motion explains, is the target's image
velocity for the feed-forward. Times in s; features in pixels of the frame camera.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..control.classical import ClassicalConfig, ClassicalFeatures, classical_features
from ..control.ibvs import interaction_matrix, pixels_to_normalised
from ..world.frame_camera import Frame, FrameCameraConfig, FrameExposure


@dataclass(frozen=True)
class FrameFeatures:
    """One frame's features: ``features`` (None: nothing segmented), the frame's exposure midpoint
    ``mid_s``, ``ready_s`` when they became usable, ``T_world_camera`` at the midpoint."""

    features: ClassicalFeatures | None
    mid_s: float
    ready_s: float
    T_world_camera: np.ndarray
    image: np.ndarray
    renders: int


class FrameSource:
    """The frame camera's features for the loop (module docstring). ``step_s``: the loop's step."""

    def __init__(self, config: FrameCameraConfig, step_s: float) -> None:
        self.config = config
        self._exposure = FrameExposure(config, step_s)
        self._pending: collections.deque[FrameFeatures] = collections.deque()
        self._mid_pose: np.ndarray | None = None
        self.current: FrameFeatures | None = None
        """The newest frame whose features are usable now (None before the first)."""
        self.previous: FrameFeatures | None = None
        self.frames = 0
        self.renders = 0

    def idle(self, t_s: float) -> None:
        """The camera is not needed at ``t_s``: nothing in progress, no features in use."""
        self._exposure.skip_to(t_s)
        self._pending.clear()
        self.current = self.previous = None

    def observe(self, t_s: float, moved_px: float, render, T_world_camera: np.ndarray, cfg: ClassicalConfig) -> bool:
        """One loop step at ``t_s``: render if the exposure wants it (``render()`` → RGB uint8), finish
        frames, and release the features whose time has come. True when a sub-render was taken."""
        rendered = False
        if self._exposure.wants_render(t_s, moved_px):
            start, end = self._exposure.current_window()
            if self._mid_pose is None or abs(t_s - 0.5 * (start + end)) < self._exposure.step_s:
                self._mid_pose = T_world_camera
            frame = self._exposure.add(t_s, render())
            self.renders += 1
            rendered = True
            if frame is not None:
                self._queue(frame, cfg)
        while self._pending and self._pending[0].ready_s <= t_s + 1e-9:
            self.previous, self.current = self.current, self._pending.popleft()
        return rendered

    def _queue(self, frame: Frame, cfg: ClassicalConfig) -> None:
        prev = self._pending[-1] if self._pending else self.current
        orientation = prev.features.orientation_rad if prev is not None and prev.features is not None else None
        feats = classical_features(frame.image, cfg, orientation)
        pose = self._mid_pose if self._mid_pose is not None else np.eye(4)
        self._pending.append(FrameFeatures(feats, frame.mid_s, frame.ready_s, pose, frame.image, frame.renders))
        self._mid_pose = None
        self.frames += 1

    def target_velocity(self, K: np.ndarray, Z: float) -> np.ndarray | None:
        """The target's image velocity (normalised units per s, stacked like s) from the last two
        usable frames: their features' change over the time between their exposure midpoints, less
        what the camera's own motion between those midpoints explains (``ṡ = L v``). None without
        two frames with features."""
        a, b = self.previous, self.current
        if a is None or b is None or a.features is None or b.features is None or b.mid_s <= a.mid_s:
            return None
        dt = b.mid_s - a.mid_s
        sa = pixels_to_normalised(a.features.points_px, K).ravel()
        sb = pixels_to_normalised(b.features.points_px, K).ravel()
        motion = pin.log6(pin.SE3(np.linalg.inv(a.T_world_camera) @ b.T_world_camera)).vector / dt
        return (sb - sa) / dt - interaction_matrix(sa.reshape(-1, 2), Z) @ motion
