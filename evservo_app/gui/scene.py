"""The 3D scene: the PA10 following the simulated joints, the table, the mobile
robot(s) at their true poses, both hand cameras as frustums and the target's path.

The robots come from the same URDFs pybullet and pinocchio load (``assets/urdf``),
through yourdfpy and :class:`viser.extras.ViserUrdf`. Poses are 4×4 ``T_world_x``
(world z up, metres); the frustums follow OpenCV camera axes, as viser's do.
A missing URDF is logged and drawn as nothing; it never stops the app.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import viser
import viser.transforms as vtf
from viser.extras import ViserUrdf

from evservo.world import assets
from evservo.world.cameras import DVS128_SPEC, RGB_SPEC

from ..logic.view import DVS, RGB, View, pose_matrix

log = logging.getLogger("evservo.app")

CAMERA_COLOURS = {DVS: (255, 120, 40), RGB: (60, 120, 255)}
CAMERA_FOV_ASPECT = {
    DVS: (np.deg2rad(DVS128_SPEC.fov_deg), DVS128_SPEC.width / DVS128_SPEC.height),
    RGB: (np.deg2rad(RGB_SPEC.fov_deg), RGB_SPEC.width / RGB_SPEC.height),
}
PATH_RGB = (230, 30, 160)
OTHER_PATH_RGB = (150, 150, 150)
PATH_SAMPLES = 400
FLOOR_BELOW_TOP_M = 0.75  # the table's legs (assets/urdf/table.urdf) reach 0.75 m below its top


def urdf_dir() -> Path:
    """The directory the core loads its URDFs from (``assets/urdf`` or ``$EVSERVO_ASSETS_DIR``)."""
    return assets.assets_dir()


def planned_paths(scenario, speed_scale: float = 1.0, samples: int = PATH_SAMPLES) -> list[np.ndarray]:
    """Each robot's planned path as (samples, 3) world points on the table top, from its
    closed-form ``state_at`` over the scripted duration plus one second (the robots go on
    straight after their last segment). Path time runs at ``speed_scale`` × sim time, so
    the geometry does not depend on it."""
    out = []
    for path in getattr(scenario, "robots", ()):
        t_end = float(path.scripted_duration_s) + 1.0
        ts = np.linspace(0.0, t_end, samples)
        states = [path.state_at(t) for t in ts]
        out.append(np.array([[st.x_m, st.y_m, assets.TABLE_TOP_Z_M + 0.003] for st in states]))
    return out


def _wxyz_position(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    T = np.asarray(T, dtype=float)
    return vtf.SO3.from_matrix(T[:3, :3]).wxyz, T[:3, 3]


def _load_urdf(server: viser.ViserServer, name: str, root: str) -> ViserUrdf | None:
    path = urdf_dir() / name
    if not path.is_file():
        log.warning("3D view: %s not found; it is left out of the scene", path)
        return None
    try:
        return ViserUrdf(server, path, root_node_name=root)
    except Exception:
        log.exception("3D view: could not load %s", path)
        return None


class Scene3D:
    """Builds the static scene once and moves its parts with :meth:`update`."""

    def __init__(
        self,
        server: viser.ViserServer,
        n_robots: int = 1,
        arm_base_pose: np.ndarray | None = None,
        table_pose: np.ndarray | None = None,
        prefix: str = "",
    ) -> None:
        """``prefix``: a scene node the whole world is drawn under (e.g. the race's second arm, whose
        node is offset); without one the ground and lights are set up too."""
        self._server = server
        self._prefix = prefix
        scene = server.scene
        if not prefix:
            scene.set_up_direction("+z")
            # No shadow maps: an extra render pass per frame for little insight, and costly in
            # software WebGL; the default lights and the environment map stay.
            scene.configure_default_lights(enabled=True, cast_shadow=False)
            scene.add_grid(
                "/ground",
                width=4.0,
                height=4.0,
                cell_size=0.25,
                position=(0.3, 0.0, assets.TABLE_TOP_Z_M - FLOOR_BELOW_TOP_M),
            )
        self._arm_root = scene.add_frame(f"{prefix}/pa10", show_axes=False)
        if arm_base_pose is not None:
            self._arm_root.wxyz, self._arm_root.position = _wxyz_position(arm_base_pose)
        self.arm = _load_urdf(server, "pa10.urdf", f"{prefix}/pa10")
        table_root = scene.add_frame(f"{prefix}/table", show_axes=False)
        if table_pose is None:
            table_pose = pose_matrix(*assets.TABLE_CENTER_XY_M, 0.0, assets.TABLE_TOP_Z_M)
        table_root.wxyz, table_root.position = _wxyz_position(table_pose)
        self.table = _load_urdf(server, "table.urdf", f"{prefix}/table")
        self._robot_roots: list[viser.FrameHandle] = []
        self.robots: list[ViserUrdf | None] = []
        self._robot_top = "two_tone"
        self._ensure_robots(n_robots)
        self._frustums: dict[str, viser.CameraFrustumHandle] = {}
        self._path_of: object = None
        self._paths: list = []
        self._last_state: np.ndarray | None = None

    def _ensure_robots(self, n: int, robot_top: str = "two_tone") -> None:
        """At least ``n`` robots of ``robot_top`` in the scene, the first ``n`` visible."""
        make = n
        if robot_top != self._robot_top:  # another top: new frames and meshes, as many robots as before
            make = max(n, len(self._robot_roots))
            for root in self._robot_roots:
                root.remove()  # with everything under it (ViserUrdf.remove removes meshes twice, and warns)
            self._robot_roots, self.robots = [], []
            self._robot_top = robot_top
        while len(self._robot_roots) < make:
            i = len(self._robot_roots)
            self._robot_roots.append(self._server.scene.add_frame(f"{self._prefix}/mobile_robot_{i}", show_axes=False))
            name = assets.mobile_robot_top_urdf(self._robot_top).name
            self.robots.append(_load_urdf(self._server, name, f"{self._prefix}/mobile_robot_{i}"))
        for i, root in enumerate(self._robot_roots):
            root.visible = i < n

    def _frustum(self, name: str) -> viser.CameraFrustumHandle:
        if name not in self._frustums:
            fov, aspect = CAMERA_FOV_ASPECT.get(name, (np.deg2rad(45.0), 1.0))
            self._frustums[name] = self._server.scene.add_camera_frustum(
                f"{self._prefix}/cameras/{name}",
                fov=fov,
                aspect=aspect,
                scale=0.08,
                thickness=0.004,
                color=CAMERA_COLOURS.get(name, (40, 40, 40)),
            )
        return self._frustums[name]

    def update(self, view: View, scenario=None) -> bool:
        """Move the arm, robots and frustums to ``view``'s state; draw ``scenario``'s paths once.

        Sends nothing when nothing moved (the page then renders no new frame); returns
        whether it sent an update."""
        if scenario is not None and scenario is not self._path_of:
            self._path_of = scenario
            self._draw_paths(scenario)
        top = getattr(scenario, "robot_top", self._robot_top)
        if top != self._robot_top or len(view.robot_poses) > len(self._robot_roots):
            self._ensure_robots(len(view.robot_poses), top)
            self._last_state = None  # new meshes: send the poses even if nothing moved
        state = np.concatenate(
            [np.ravel(view.q) if view.q is not None else np.zeros(0)] + [T[:3, :].ravel() for T in view.robot_poses]
        )
        if (
            self._last_state is not None
            and state.shape == self._last_state.shape
            and np.allclose(state, self._last_state, atol=1e-5, rtol=0.0)
        ):
            return False
        self._last_state = state
        if self.arm is not None and view.q is not None:
            n = len(self.arm.get_actuated_joint_names())
            q = np.zeros(n)
            q[: min(n, len(view.q))] = view.q[:n]
            self.arm.update_cfg(q)
        self._ensure_robots(len(view.robot_poses), top)
        for root, T in zip(self._robot_roots, view.robot_poses):
            root.wxyz, root.position = _wxyz_position(T)
        for name, T in view.camera_poses.items():
            frustum = self._frustum(name)
            frustum.wxyz, frustum.position = _wxyz_position(T)
        return True

    def _draw_paths(self, scenario) -> None:
        for handle in self._paths:
            handle.remove()
        self._paths = []
        target = getattr(scenario, "target_robot", 0)
        for i, pts in enumerate(planned_paths(scenario)):
            segments = np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)
            colour = PATH_RGB if i == target else OTHER_PATH_RGB
            self._paths.append(
                self._server.scene.add_line_segments(
                    f"{self._prefix}/paths/robot_{i}", points=segments, colors=colour, thickness=0.004
                )
            )
