"""PA10 kinematics with pinocchio, from the same URDF pybullet loads.

Poses are ``T_world_frame`` (4×4, metres) with the arm's base at the world origin (the
world frame of :mod:`evservo.world.sim`). Jacobians map joint velocities q̇ (7, rad/s) to the
frame's twist ``(vx, vy, vz, wx, wy, wz)`` expressed in that frame (pinocchio's LOCAL): for a
camera frame, the camera twist of docs/conventions.md, in m/s and rad/s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from ..world import assets

__all__ = ["ArmKinematics", "view_pose_q"]


class ArmKinematics:
    """Forward kinematics and frame Jacobians of the PA10-7C (7 joints j1..j7, rad).

    Frames: ``"dvs_optical"``, ``"rgb_optical"`` (OpenCV axes), ``"flange"``, or any URDF link.
    Not thread-safe (one pinocchio Data is reused); make one instance per thread.
    """

    def __init__(self, urdf_path: Path | str | None = None) -> None:
        path = Path(urdf_path) if urdf_path is not None else assets.pa10_urdf()
        if not path.is_file():
            raise FileNotFoundError(
                f"PA10 URDF not found at {path}; pass an existing file or use the default "
                f"(assets/urdf/pa10.urdf, regenerate with `python assets/urdf/make_urdf.py`)"
            )
        self.urdf_path = path
        self.model = pin.buildModelFromUrdf(str(path))
        self.data = self.model.createData()
        names = tuple(self.model.names[1:])
        if self.model.nq != 7 or self.model.nv != 7 or names != assets.ARM_JOINT_NAMES:
            raise ValueError(
                f"{path} must describe 7 revolute joints {assets.ARM_JOINT_NAMES}; "
                f"got nq={self.model.nq}, joints {names}"
            )
        self._frame_ids: dict[str, int] = {}
        self._lower = np.array(self.model.lowerPositionLimit, dtype=np.float64)
        self._upper = np.array(self.model.upperPositionLimit, dtype=np.float64)
        self._velocity = np.array(self.model.velocityLimit, dtype=np.float64)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """``("j1", …, "j7")``: the PA10's S1, S2, S3, E1, E2, W1, W2."""
        return assets.ARM_JOINT_NAMES

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` joint position limits, each (7,) in rad, from the URDF."""
        return self._lower.copy(), self._upper.copy()

    @property
    def velocity_limits(self) -> np.ndarray:
        """Joint speed limits (7,) in rad/s (symmetric: |q̇_i| ≤ limit_i), from the URDF."""
        return self._velocity.copy()

    @property
    def home_q(self) -> np.ndarray:
        """Home joint positions (7,) rad: both cameras 0.6 m above the table, looking straight down."""
        return np.array(assets.PA10_HOME_Q, dtype=np.float64)

    def _frame_id(self, frame: str) -> int:
        fid = self._frame_ids.get(frame)
        if fid is None:
            if not self.model.existFrame(frame):
                links = [f.name for f in self.model.frames if f.type == pin.FrameType.BODY]
                raise ValueError(f"unknown frame {frame!r}; the PA10 URDF has links {links}")
            fid = self._frame_ids[frame] = self.model.getFrameId(frame)
        return fid

    def _q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (7,) or not np.isfinite(q).all():
            raise ValueError(f"q must be 7 finite joint positions (rad), got shape {q.shape}")
        return q

    def camera_pose(self, q: np.ndarray, frame: str = assets.DVS_FRAME) -> np.ndarray:
        """``T_world_frame`` (4×4) of ``frame`` at joint positions ``q`` (7, rad)."""
        fid = self._frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        return self.data.oMf[fid].homogeneous.copy()

    def camera_poses(self, q: np.ndarray, frames=assets.CAMERA_FRAMES) -> dict[str, np.ndarray]:
        """``{frame: T_world_frame}`` (4×4 each) at ``q`` (7, rad), from one forward kinematics pass."""
        ids = [self._frame_id(f) for f in frames]
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        return {f: self.data.oMf[i].homogeneous.copy() for f, i in zip(frames, ids)}

    def camera_jacobian(self, q: np.ndarray, frame: str = assets.DVS_FRAME) -> np.ndarray:
        """The (6, 7) Jacobian from q̇ (rad/s) to ``frame``'s twist (v, ω) expressed in ``frame`` (LOCAL)."""
        fid = self._frame_id(frame)
        return pin.computeFrameJacobian(self.model, self.data, self._q(q), fid, pin.LOCAL).copy()


def view_pose_q(kin: ArmKinematics, view_xy_m, iterations: int = 200) -> np.ndarray:
    """Joint positions (7, rad) that put the DVS straight above ``view_xy_m`` (world, m) at the home
    height and orientation: damped least squares on the camera pose error, from the home pose."""
    q = kin.home_q
    T_goal = kin.camera_pose(q, assets.DVS_FRAME)
    T_goal[0, 3], T_goal[1, 3] = view_xy_m
    for _ in range(iterations):
        T = kin.camera_pose(q, assets.DVS_FRAME)
        R = T[:3, :3]
        err = np.concatenate((R.T @ (T_goal[:3, 3] - T[:3, 3]), pin.log3(R.T @ T_goal[:3, :3])))
        if np.linalg.norm(err) < 1e-10:
            break
        J = kin.camera_jacobian(q, assets.DVS_FRAME)
        q = q + J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), err)
    lower, upper = kin.joint_limits
    if np.linalg.norm(err) > 1e-6 or np.any(q < lower) or np.any(q > upper):
        raise ValueError(
            f"camera_start_xy_m {tuple(view_xy_m)} cannot be reached by the arm at the home height "
            f"(pose error {np.linalg.norm(err):.2e}); choose a point nearer (0.65, -0.03)"
        )
    return q
