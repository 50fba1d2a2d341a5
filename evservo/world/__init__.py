"""The simulated world: the pybullet scene (PA10, table, mobile robots), the hand cameras and their
rendering, the robots' paths, and the URDF assets.

World frame z up, metres, radians; camera poses ``T_world_camera`` with OpenCV axes (docs/conventions.md).
"""

from .._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "CAMERA_FRAMES": ".assets",
        "DVS_FRAME": ".assets",
        "RGB_FRAME": ".assets",
        "ROBOT_TOPS": ".assets",
        "DVS128_SPEC": ".cameras",
        "FrameCameraConfig": ".frame_camera",
        "RGB_SPEC": ".cameras",
        "CameraSpec": ".cameras",
        "project_points": ".cameras",
        "SEGMENT_KINDS": ".paths",
        "Accelerate": ".paths",
        "Cruise": ".paths",
        "RobotPath": ".paths",
        "RobotState": ".paths",
        "Stop": ".paths",
        "Turn": ".paths",
        "Wait": ".paths",
        "World": ".sim",
        "WorldConfig": ".sim",
        "add_table_surround": ".surround",
    },
)
