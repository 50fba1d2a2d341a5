"""The closed loop by hand, one 1 ms packet at a time: world → DVS → pipeline → IBVS → joint velocities.

    .venv/bin/python examples/loop_by_hand.py [--seconds 1.0]

It prints the packet's events, whether there is an AVF, the features' error and the joint speed every
100 ms, then how long after the start the arm got its first command.

The textured robot waits 0.5 s under the camera, then starts suddenly; the arm follows on its AVF.
This is :class:`evservo.ClosedLoop` without the stage machine (the band is fixed where its stage 1
puts it for this top), the frame camera, adaptive sampling and the drive's command cycle.
"""

from __future__ import annotations

import argparse

import numpy as np

from evservo import DVS128, DVSSensor, EventPipeline, PipelineConfig, SensorConfig
from evservo.control.arm import ArmControllerConfig, camera_twist_to_qdot
from evservo.control.desired import default_sd_path, load_sd
from evservo.control.ibvs import IBVSConfig, ibvs_twist, pixels_to_normalised
from evservo.control.kinematics import ArmKinematics, view_pose_q
from evservo.events import seconds_to_us
from evservo.loop import builtin
from evservo.loop.gains import source_gain_per_s
from evservo.pipeline.config import ClassifyConfig
from evservo.world.assets import DVS_FRAME as DVS
from evservo.world.assets import HOME_CAMERA_HEIGHT_M, TABLE_TOP_Z_M
from evservo.world.sim import World, WorldConfig
from evservo.world.surround import add_table_surround

DT_S = 1e-3  # one DVS packet = one control period (s)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1.0, help="simulated seconds")
    args = ap.parse_args(argv)

    path = builtin("sudden-start-textured").target  # wait 0.5 s, accelerate at 5 m/s², cruise at 0.3 m/s
    kin = ArmKinematics()  # pinocchio, from the same URDF as pybullet
    q0 = view_pose_q(kin, (path.start_x_m, path.start_y_m))  # the DVS looks straight down at the robot
    start = path.state_at(0.0)
    robot = (start.x_m, start.y_m, start.yaw_rad)
    world = World(WorldConfig(physics_dt_s=DT_S, robot_poses=(robot,), home_q_rad=tuple(q0), robot_top="textured"))
    add_table_surround(world)  # a grey floor past the table's edges: no false edges in view
    K, top_z = world.intrinsics(DVS), TABLE_TOP_Z_M + world.robot_top_height_m(0)

    dvs = SensorConfig()  # 128 × 128, thresholds with mismatch, noise, refractory period, 15 µs latency
    sensor = DVSSensor(dvs, DVS128, seed=0)
    sensor.reset(0, world.render_intensity(DVS))
    pipeline = EventPipeline(PipelineConfig(classify=ClassifyConfig(tau1_us=7_400, tau2_us=67_000)))
    s_d = pixels_to_normalised(load_sd(default_sd_path("textured"))[DVS].points_px, K).ravel()
    # the AVF's own gain on this top (the map's pick, evservo/loop/gains.py), translation only: the AVF's
    # orientation is not what events measure well (docs/results.md, the rotation gate)
    ibvs = IBVSConfig(lambda_per_s=source_gain_per_s("avf", "textured"), dofs="translation")
    arm = ArmControllerConfig(posture_q_rad=tuple(q0))

    first_command_s = None
    for k in range(1, round(args.seconds / DT_S) + 1):
        t_s = k * DT_S
        st = path.state_at(t_s)  # 1. the world: the robot moves on its path
        world.set_robot_pose(0, st.x_m, st.y_m, st.yaw_rad)
        T = world.camera_pose(DVS)  # 2. the DVS: a render, the events since the last one
        events = sensor.step(seconds_to_us(t_s), world.render_intensity(DVS, T))
        result = pipeline.process(events, seconds_to_us(t_s) + dvs.latency_us)  # 3. filter … clusters → AVF
        twist, error_px = np.zeros(6), float("nan")  # 4. IBVS on the AVF (none: stand still)
        if result.avf is not None:
            s = pixels_to_normalised(result.avf.points_px, K).ravel()
            twist = ibvs_twist(s, s_d, T[2, 3] - top_z, ibvs)  # depth: the camera's height above the top
            error_px = float(np.mean(np.linalg.norm((s - s_d).reshape(4, 2), axis=1))) * K[0, 0]
        q = world.joint_positions()  # 5. the camera twist → joint velocities, within the joint limits
        qdot = camera_twist_to_qdot(
            kin, q, twist, arm, frame=DVS, table_z=TABLE_TOP_Z_M, desired_height_m=HOME_CAMERA_HEIGHT_M
        )
        world.step(qdot, DT_S)  # 6. pybullet moves the arm under that command for one packet
        if first_command_s is None and np.any(twist):
            first_command_s = t_s
        if k % 100 == 0:
            avf = "AVF" if result.avf is not None else "no AVF"
            speed = np.linalg.norm(qdot)
            print(f"t {t_s:4.2f} s  {len(events):4d} events  {avf:6s}  error {error_px:5.1f} px  |q̇| {speed:.3f} rad/s")
    world.close()
    after = "none" if first_command_s is None else f"{1000 * (first_command_s - 0.5):.0f} ms after the start"
    print(f"first command: {after}")


if __name__ == "__main__":
    main()
