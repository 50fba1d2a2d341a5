"""Control: IBVS on four image points, the arm's joint velocities, the classical features, the stage
machine and the desired features s_d.

Camera twists ``(vx, vy, vz, wx, wy, wz)`` are in the camera frame (m/s, rad/s); image points in
pixels or normalised coordinates as each function says (docs/conventions.md).
"""

from .._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "ArmControllerConfig": ".arm",
        "camera_twist_to_qdot": ".arm",
        "dls_pseudoinverse": ".arm",
        "hold_correction_twist": ".arm",
        "ClassicalConfig": ".classical",
        "ClassicalFeatures": ".classical",
        "classical_features": ".classical",
        "points_from_axis": ".classical",
        "DesiredFeatures": ".desired",
        "default_sd_path": ".desired",
        "load_sd": ".desired",
        "sd_to_json": ".desired",
        "DOF_COLUMNS": ".ibvs",
        "IBVSConfig": ".ibvs",
        "ibvs_twist": ".ibvs",
        "interaction_matrix": ".ibvs",
        "limit_twist": ".ibvs",
        "normalised_to_pixels": ".ibvs",
        "pixels_to_normalised": ".ibvs",
        "ArmKinematics": ".kinematics",
        "view_pose_q": ".kinematics",
        "MODES": ".stages",
        "EVENT_SOURCES": ".stages",
        "STAGE_NAMES": ".stages",
        "StageConfig": ".stages",
        "StageDecision": ".stages",
        "StageMachine": ".stages",
    },
)
