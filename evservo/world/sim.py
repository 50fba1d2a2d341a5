"""The pybullet world: the PA10 with its two hand cameras, the table, and the mobile robots.

A :class:`World` owns one pybullet DIRECT client (never the GUI). The arm is driven by
joint velocity commands through pybullet's velocity motors (``VELOCITY_CONTROL``, solved by the
direct MLCP solver), each motor's torque bounded by its joint's URDF effort (the PA10-7C's rated
torques: :mod:`evservo.control.arm_drive`), so the arm reaches a commanded speed as fast as its
motors and inertia allow; pybullet keeps the joint limits and the arm's contacts with the table.
The world does not clip joint speeds: that is the controller's job (evservo.control.arm).
The mobile robots are fixed-base bodies placed kinematically by :meth:`World.set_robot_pose`
(a path module decides where they are); their poses are those of the URDF's base link frame (for
the mobile robot: on the ground under its centre), not of pybullet's base centre of mass.
Frames and units as in docs/conventions.md:
world z up, metres, radians, camera poses ``T_world_camera`` with OpenCV axes.

Same config and same calls give the same joint positions and the same images, bit for bit.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import weakref
from dataclasses import dataclass

import numpy as np
import pybullet as p

from ..images import rgb_to_intensity
from . import assets
from .cameras import DVS128_SPEC, RGB_SPEC, CameraSpec, project_points, render
from .raster import FastRenderer
from .renderers import RENDERERS, check_renderer

__all__ = ["RENDERERS", "WorldConfig", "World", "project_points"]


@contextlib.contextmanager
def _quiet_c_stdout():
    """Send what C code writes to file descriptor 1 to /dev/null for the duration (Python's own
    stdout is flushed first, so nothing of ours is lost or reordered).

    C writes to descriptor 1 whatever ``sys.stdout`` is: a Python stream captured into a ``StringIO``
    (``contextlib.redirect_stdout``, a notebook's) does not catch it, so descriptor 1 is the one hidden."""
    try:
        saved = os.dup(1)
    except OSError:  # no descriptor 1 (closed): nothing to hide
        yield
        return
    for stream in (sys.stdout, sys.__stdout__):  # the captured one and the one on descriptor 1
        with contextlib.suppress(AttributeError, ValueError, OSError):  # None or closed
            stream.flush()
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


@dataclass(frozen=True)
class WorldConfig:
    """Parameters of the simulated scene.

    ``physics_dt_s``: pybullet's fixed time step (s); :meth:`World.step` takes whole numbers of them.
    ``robot_poses``: one ``(x_m, y_m, yaw_rad)`` per mobile robot on the table top (world frame,
    yaw about +z from +x); their number is the robot count (0..8).
    ``table_height_m``: world z of the table top. ``table_center_xy_m``: its centre (x, y).
    ``home_q_rad``: the arm's initial joint positions (7, rad), inside the URDF's limits.
    ``dvs_camera`` / ``rgb_camera``: the specs of the ``dvs_optical`` and ``rgb_optical`` cameras.
    ``motor_force_nm``: None (default) bounds each velocity motor's torque by its joint's URDF
    effort; a number (N·m) bounds all seven by it instead (e.g. a very large one makes the motors
    reach any q̇ within a physics step). ``gravity_m_s2`` along −z.
    ``robot_top``: the mobile robots' top, one of :data:`evservo.world.assets.ROBOT_TOPS`
    (``"two_tone"``, the default, or ``"textured"``).
    ``renderer``: how the hand cameras are rendered, one of :data:`evservo.world.renderers.RENDERERS`:
    ``"fast"`` (the default: the scene's primitives with exact area coverage, :mod:`evservo.world.raster`)
    or ``"pybullet"`` (the TinyRenderer, kept as the reference).
    """

    physics_dt_s: float = 1e-3
    robot_poses: tuple[tuple[float, float, float], ...] = ((0.65, 0.0, 0.0),)
    table_height_m: float = assets.TABLE_TOP_Z_M
    table_center_xy_m: tuple[float, float] = assets.TABLE_CENTER_XY_M
    home_q_rad: tuple[float, ...] = tuple(float(v) for v in assets.PA10_HOME_Q)
    dvs_camera: CameraSpec = DVS128_SPEC
    rgb_camera: CameraSpec = RGB_SPEC
    motor_force_nm: float | None = None
    gravity_m_s2: float = 9.81
    robot_top: str = "two_tone"
    renderer: str = "fast"

    def __post_init__(self) -> None:
        check_renderer(self.renderer, "WorldConfig.renderer")
        if not 1e-5 <= self.physics_dt_s <= 0.02:
            raise ValueError(f"WorldConfig.physics_dt_s must be in [1e-5, 0.02] s, got {self.physics_dt_s!r}")
        if not 0 <= len(self.robot_poses) <= 8:
            raise ValueError(
                f"WorldConfig.robot_poses holds 0..8 (x_m, y_m, yaw_rad) poses, got {len(self.robot_poses)}"
            )
        for i, pose in enumerate(self.robot_poses):
            if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
                raise ValueError(f"WorldConfig.robot_poses[{i}] must be a finite (x_m, y_m, yaw_rad), got {pose!r}")
        if not math.isfinite(self.table_height_m):
            raise ValueError(f"WorldConfig.table_height_m must be finite, got {self.table_height_m!r}")
        if len(self.home_q_rad) != 7 or not all(math.isfinite(v) for v in self.home_q_rad):
            raise ValueError(f"WorldConfig.home_q_rad must be 7 finite joint positions (rad), got {self.home_q_rad!r}")
        if self.motor_force_nm is not None and not self.motor_force_nm > 0:
            raise ValueError(
                f"WorldConfig.motor_force_nm must be > 0 N·m or None (the URDF's efforts), got {self.motor_force_nm!r}"
            )
        if not self.gravity_m_s2 >= 0:
            raise ValueError(f"WorldConfig.gravity_m_s2 must be >= 0, got {self.gravity_m_s2!r}")
        if self.robot_top not in assets.ROBOT_TOPS:
            raise ValueError(f"WorldConfig.robot_top must be one of {assets.ROBOT_TOPS}, got {self.robot_top!r}")

    @property
    def robot_count(self) -> int:
        """Number of mobile robots."""
        return len(self.robot_poses)


class World:
    """The simulated scene in one pybullet DIRECT client. Use as a context manager or call :meth:`close`."""

    def __init__(self, config: WorldConfig | None = None) -> None:
        self.config = config if config is not None else WorldConfig()
        paths = (
            assets.pa10_urdf(),
            assets.table_urdf(),
            assets.mobile_robot_top_urdf(self.config.robot_top),
        )  # fail early
        self.client = p.connect(p.DIRECT)
        self._finalizer = weakref.finalize(self, _disconnect, self.client)
        try:
            self._build(paths)
        except BaseException:
            self.close()
            raise

    def _build(self, paths) -> None:
        cfg, c = self.config, self.client
        p.resetSimulation(physicsClientId=c)
        # The direct MLCP (Dantzig) solver makes the velocity motors reach q̇ exactly (to ~1e-13); the
        # default iterative solver left errors of ~0.1 % in the commanded joint speeds (measured).
        with _quiet_c_stdout():  # pybullet prints "switched solver" from C at every world
            p.setPhysicsEngineParameter(
                fixedTimeStep=cfg.physics_dt_s,
                deterministicOverlappingPairs=1,
                constraintSolverType=p.CONSTRAINT_SOLVER_LCP_DANTZIG,
                physicsClientId=c,
            )
        p.setGravity(0, 0, -cfg.gravity_m_s2, physicsClientId=c)
        cx, cy = cfg.table_center_xy_m
        self.table_id = p.loadURDF(str(paths[1]), [cx, cy, cfg.table_height_m], useFixedBase=True, physicsClientId=c)
        self.arm_id = p.loadURDF(
            str(paths[0]), [0, 0, 0], useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c
        )
        self._links: dict[str, int] = {}
        joints: dict[str, int] = {}
        limits: dict[str, tuple[float, float, float, float]] = {}
        for j in range(p.getNumJoints(self.arm_id, physicsClientId=c)):
            info = p.getJointInfo(self.arm_id, j, physicsClientId=c)
            self._links[info[12].decode()] = j
            joints[info[1].decode()] = j
            if info[2] == p.JOINT_REVOLUTE:
                limits[info[1].decode()] = (info[8], info[9], info[10], info[11])
            p.changeDynamics(self.arm_id, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0, physicsClientId=c)
        self._joints = [joints[name] for name in assets.ARM_JOINT_NAMES]
        lim = np.array([limits[name] for name in assets.ARM_JOINT_NAMES])
        missing = [n for n, (_, _, effort, speed) in zip(assets.ARM_JOINT_NAMES, lim) if not (effort > 0 and speed > 0)]
        if missing:
            raise ValueError(
                f"{paths[0]}: joints {missing} lack a <limit effort=... velocity=...> (N·m, rad/s > 0); "
                f"the arm's drive needs both (regenerate with `python assets/urdf/make_urdf.py`)"
            )
        self.joint_lower_rad, self.joint_upper_rad = lim[:, 0].copy(), lim[:, 1].copy()
        self.joint_efforts_nm, self.joint_velocity_limits_rad_s = lim[:, 2].copy(), lim[:, 3].copy()
        force = cfg.motor_force_nm
        self._motor_forces = list(self.joint_efforts_nm) if force is None else [float(force)] * 7
        home = np.asarray(cfg.home_q_rad, dtype=np.float64)
        if np.any(home < self.joint_lower_rad) or np.any(home > self.joint_upper_rad):
            raise ValueError(
                f"WorldConfig.home_q_rad {home.round(4).tolist()} is outside the joint limits "
                f"[{self.joint_lower_rad.round(4).tolist()}, {self.joint_upper_rad.round(4).tolist()}] rad"
            )
        self.set_joint_positions(home)
        self.robot_ids = [
            p.loadURDF(str(paths[2]), [0, 0, cfg.table_height_m], useFixedBase=True, physicsClientId=c)
            for _ in cfg.robot_poses
        ]
        # pybullet's base pose is that of the base's inertial frame (its centre of mass), the URDF's
        # <inertial><origin> in the link frame; set_robot_pose and robot_pose compose with it.
        self._robot_inertial = [tuple(p.getDynamicsInfo(b, -1, physicsClientId=c)[3:5]) for b in self.robot_ids]
        self._robot_placed: dict[int, tuple[float, float, float]] = {}  # the pose set_robot_pose last gave pybullet
        for i, (x, y, yaw) in enumerate(cfg.robot_poses):
            self.set_robot_pose(i, x, y, yaw)
        self._specs = {assets.DVS_FRAME: cfg.dvs_camera, assets.RGB_FRAME: cfg.rgb_camera}
        self._fast = FastRenderer(c) if cfg.renderer == "fast" else None
        self._step_count = 0

    # --- time and stepping -------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Simulated time since construction (s): physics steps × physics_dt_s."""
        return self._step_count * self.config.physics_dt_s

    def step(self, qdot: np.ndarray, dt_s: float) -> None:
        """Command joint velocities ``qdot`` (7, rad/s) and advance physics by ``dt_s`` seconds.

        ``dt_s`` must be a whole number (≥ 1) of ``physics_dt_s``. The command is held over the
        interval. Speed limits are the controller's job: the world applies what it is given.
        """
        qdot = np.asarray(qdot, dtype=np.float64)
        if qdot.shape != (7,) or not np.all(np.isfinite(qdot)):
            raise ValueError(f"qdot must be 7 finite joint velocities (rad/s), got shape {qdot.shape}")
        n = round(dt_s / self.config.physics_dt_s) if math.isfinite(dt_s) else 0
        if n < 1 or abs(n * self.config.physics_dt_s - dt_s) > 1e-9 * max(1.0, dt_s):
            raise ValueError(
                f"dt_s must be a positive whole multiple of physics_dt_s={self.config.physics_dt_s} s, "
                f"got {dt_s!r}; change dt_s or WorldConfig.physics_dt_s"
            )
        c = self.client
        p.setJointMotorControlArray(
            self.arm_id,
            self._joints,
            p.VELOCITY_CONTROL,
            targetVelocities=qdot.tolist(),
            forces=self._motor_forces,
            physicsClientId=c,
        )
        for _ in range(n):
            p.stepSimulation(physicsClientId=c)
        self._step_count += n

    # --- arm -----------------------------------------------------------------------------
    def joint_positions(self) -> np.ndarray:
        """Arm joint positions (7,) in rad, j1..j7."""
        states = p.getJointStates(self.arm_id, self._joints, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def joint_velocities(self) -> np.ndarray:
        """Arm joint velocities (7,) in rad/s after the last physics step."""
        states = p.getJointStates(self.arm_id, self._joints, physicsClientId=self.client)
        return np.array([s[1] for s in states])

    def set_joint_positions(self, q: np.ndarray) -> None:
        """Place the arm at ``q`` (7, rad) at rest, kinematically (no physics), and hold it there."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q must be 7 finite joint positions (rad), got shape {q.shape}")
        for j, v in zip(self._joints, q):
            p.resetJointState(self.arm_id, j, float(v), 0.0, physicsClientId=self.client)
        p.setJointMotorControlArray(
            self.arm_id,
            self._joints,
            p.VELOCITY_CONTROL,
            targetVelocities=[0.0] * 7,
            forces=self._motor_forces,
            physicsClientId=self.client,
        )

    def link_pose(self, link: str) -> np.ndarray:
        """World pose (4×4) of URDF link ``link`` of the arm (its link frame, not its centre of mass)."""
        if link not in self._links:
            raise ValueError(f"unknown arm link {link!r}; the PA10 has {sorted(self._links)}")
        state = p.getLinkState(
            self.arm_id, self._links[link], computeForwardKinematics=True, physicsClientId=self.client
        )
        return _pose_matrix(state[4], state[5])

    # --- cameras -------------------------------------------------------------------------
    def _spec(self, name: str) -> CameraSpec:
        if name not in self._specs:
            raise ValueError(f"unknown camera {name!r}; the cameras are {list(self._specs)}")
        return self._specs[name]

    def camera_spec(self, name: str) -> CameraSpec:
        """The :class:`CameraSpec` of camera ``name`` (``"dvs_optical"`` or ``"rgb_optical"``)."""
        return self._spec(name)

    def camera_pose(self, name: str) -> np.ndarray:
        """``T_world_camera`` (4×4, OpenCV axes) of camera ``name`` from pybullet's link state."""
        self._spec(name)
        return self.link_pose(name)

    def intrinsics(self, name: str) -> np.ndarray:
        """The 3×3 intrinsics K (pixels) of camera ``name`` (a copy)."""
        return self._spec(name).intrinsics()

    def render(self, name: str, T_world_camera: np.ndarray | None = None) -> np.ndarray:
        """What camera ``name`` sees: RGB uint8 ``(H, W, 3)``, flat lighting, by ``config.renderer``
        (fast: each pixel the mean over its square, truncated to 8 bits like the TinyRenderer's), from
        its own pose or from ``T_world_camera`` (4×4, OpenCV axes) when given."""
        spec = self._spec(name)
        T = self.camera_pose(name) if T_world_camera is None else T_world_camera
        if self._fast is not None:
            return self._fast.render_rgb(spec, T)
        return render(self.client, spec, T)

    def render_intensity(self, name: str, T_world_camera: np.ndarray | None = None) -> np.ndarray:
        """What camera ``name`` sees as linear grey intensities 0..1, float64 ``(H, W)``: Rec. 601 luma
        (:data:`evservo.images.RGB_LUMA_WEIGHTS`) of the material colours, not quantised (fast
        renderer), or of the TinyRenderer's 8-bit render (pybullet); pose as for :meth:`render`."""
        spec = self._spec(name)
        T = self.camera_pose(name) if T_world_camera is None else T_world_camera
        if self._fast is not None:
            return self._fast.render_float(spec, T, grey=True)
        return rgb_to_intensity(render(self.client, spec, T))

    @property
    def fast_renderer(self) -> FastRenderer | None:
        """This world's :class:`~evservo.world.raster.FastRenderer` (None with ``renderer="pybullet"``);
        its ``render_float`` gives the unquantised colour image of any camera spec and pose."""
        return self._fast

    def refresh_render_scene(self) -> None:
        """Make the fast renderer read every body's visual shapes again at its next render. Bodies
        added or removed are noticed on their own; call this after ``changeVisualShape``, or when a
        removed body's id was reused by a new one. (Nothing to do for the TinyRenderer.)"""
        if self._fast is not None:
            self._fast.refresh()

    # --- mobile robots ---------------------------------------------------------------------
    def _robot(self, i: int) -> int:
        if not 0 <= i < len(self.robot_ids):
            raise ValueError(f"robot index must be in 0..{len(self.robot_ids) - 1}, got {i!r}")
        return self.robot_ids[i]

    def set_robot_pose(self, i: int, x: float, y: float, yaw: float) -> None:
        """Place mobile robot ``i`` kinematically: its URDF base link frame at (x, y) m on the table
        top (world z = ``table_height_m``), heading ``yaw`` rad about +z from +x."""
        if not all(math.isfinite(v) for v in (x, y, yaw)):
            raise ValueError(f"robot pose must be finite (x_m, y_m, yaw_rad), got {(x, y, yaw)!r}")
        if _same_floats(self._robot_placed.get(i), (x, y, yaw)):
            return  # placed there already: pybullet would be given the very same base pose again
        link_orn = p.getQuaternionFromEuler([0.0, 0.0, yaw])
        com_pos, com_orn = _compose((x, y, self.config.table_height_m), link_orn, *self._robot_inertial_frame(i))
        p.resetBasePositionAndOrientation(
            self._robot(i), com_pos.tolist(), com_orn.tolist(), physicsClientId=self.client
        )
        self._robot_placed[i] = (x, y, yaw)

    def robot_pose(self, i: int) -> tuple[float, float, float]:
        """Pose of mobile robot ``i``'s URDF base link frame: (x_m, y_m, yaw_rad), world frame, yaw in (−π, π]."""
        pos, orn = self.robot_link_pose(i)
        return float(pos[0]), float(pos[1]), float(p.getEulerFromQuaternion(orn)[2])

    def robot_link_pose(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) m and quaternion (x, y, z, w) of mobile robot ``i``'s URDF base link frame."""
        com_pos, com_orn = p.getBasePositionAndOrientation(self._robot(i), physicsClientId=self.client)
        return _compose(com_pos, com_orn, *_invert(*self._robot_inertial_frame(i)))

    def robot_top_height_m(self, i: int) -> float:
        """Height (m) above the table top of mobile robot ``i``'s highest visual point, in its base
        link frame from the URDF's visual shapes (boxes, spheres, cylinders, capsules exactly; a mesh
        by its link's AABB, which pybullet pads by its collision margin). For the mobile robots: the
        plane of their top, where the features lie (0.06 m)."""
        b, c = self._robot(i), self.client
        base_pos, base_orn = self.robot_link_pose(i)
        to_base = _invert(base_pos, base_orn)
        top = -math.inf
        for shape in p.getVisualShapeData(b, physicsClientId=c):
            link = shape[1]
            if link == -1:
                link_in_base = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
            else:
                state = p.getLinkState(b, link, computeForwardKinematics=True, physicsClientId=c)
                link_in_base = _compose(*to_base, state[4], state[5])
            pos, orn = _compose(*link_in_base, shape[5], shape[6])
            z = _shape_top_z(shape[2], shape[3], pos, orn)
            if z is None:  # a mesh: its link's AABB, in the world, back to the table's height
                z = p.getAABB(b, link, physicsClientId=c)[1][2] - base_pos[2]
            top = max(top, z)
        return float(top)

    def _robot_inertial_frame(self, i: int) -> tuple[tuple, tuple]:
        self._robot(i)
        return self._robot_inertial[i]

    # --- lifetime ----------------------------------------------------------------------------
    def close(self) -> None:
        """Disconnect the pybullet client (idempotent)."""
        self._finalizer()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _disconnect(client: int) -> None:
    if p.isConnected(client):
        p.disconnect(client)


def _same_floats(a, b) -> bool:
    """Whether the float tuples ``a`` and ``b`` (``a`` may be None) hold the very same values, the
    sign of a zero included (−0.0 == 0.0 in Python, yet they may round differently downstream)."""
    return a is not None and a == b and all(math.copysign(1.0, u) == math.copysign(1.0, v) for u, v in zip(a, b))


def _quat_mul(a, b) -> np.ndarray:
    """Hamilton product a·b of quaternions (x, y, z, w), in double precision."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def _rotate(q, v) -> np.ndarray:
    return np.array(p.getMatrixFromQuaternion(list(q))).reshape(3, 3) @ np.asarray(v, dtype=np.float64)


def _compose(pos_a, orn_a, pos_b, orn_b) -> tuple[np.ndarray, np.ndarray]:
    """Pose a∘b (position, quaternion x, y, z, w) in double precision (pybullet's multiplyTransforms
    rounds to float32: ~2e-8 m at 0.65 m)."""
    return np.asarray(pos_a, dtype=np.float64) + _rotate(orn_a, pos_b), _quat_mul(orn_a, orn_b)


def _invert(pos, orn) -> tuple[np.ndarray, np.ndarray]:
    conj = np.array([-orn[0], -orn[1], -orn[2], orn[3]], dtype=np.float64)
    return -_rotate(conj, pos), conj


def _shape_top_z(geometry: int, dims, position, quaternion_xyzw) -> float | None:
    """Highest z of a visual shape of pybullet's ``getVisualShapeData`` dimensions placed at
    ``position`` / ``quaternion_xyzw`` (a frame with z up); None for a mesh or plane."""
    R = np.array(p.getMatrixFromQuaternion(quaternion_xyzw)).reshape(3, 3)
    z = float(position[2])
    if geometry == p.GEOM_BOX:
        return z + float(np.abs(R[2]) @ (np.asarray(dims[:3]) / 2))
    if geometry == p.GEOM_SPHERE:
        return z + float(dims[0])
    if geometry in (p.GEOM_CYLINDER, p.GEOM_CAPSULE):
        length, radius = float(dims[0]), float(dims[1])  # pybullet reports (length, radius)
        axis_z = abs(float(R[2, 2]))
        rim = radius if geometry == p.GEOM_CAPSULE else radius * math.sqrt(max(0.0, 1.0 - axis_z**2))
        return z + axis_z * length / 2 + rim
    return None


def _pose_matrix(position, quaternion_xyzw) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.array(p.getMatrixFromQuaternion(quaternion_xyzw)).reshape(3, 3)
    T[:3, 3] = position
    return T
