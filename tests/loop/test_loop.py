"""The closed loop: scene set-up, the hold terms, zero command without features, the frame
camera's pipeline delay, settings and forcing, s_d capture, and the two-robot classes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from evservo.control.classical import classical_features
from evservo.control.kinematics import ArmKinematics, view_pose_q
from evservo.loop import DVS, DVS_HOME_VIEW_XY_M, RGB, ClosedLoop, LoopSettings, builtin
from evservo.world.cameras import project_points
from evservo.world.sim import World, WorldConfig
from evservo.world.surround import add_table_surround

pytestmark = pytest.mark.slow  # closed-loop runs of simulated seconds


def _run(loop: ClosedLoop, seconds: float) -> list:
    snaps = []
    while loop.snapshot.sim_time_s < seconds - 1e-9:
        snaps.append(loop.step())
    return snaps


def _axis_hit_xy(T: np.ndarray) -> np.ndarray:
    """Where the optical axis (camera +z) meets the table plane z = 0."""
    o, d = T[:3, 3], T[:3, 2]
    return (o + d * (-o[2] / d[2]))[:2]


def test_dvs_home_view_point_matches_the_world():
    with World(WorldConfig(robot_poses=())) as w:
        assert _axis_hit_xy(w.camera_pose(DVS)) == pytest.approx(DVS_HOME_VIEW_XY_M, abs=2e-3)


def test_view_pose_puts_the_camera_over_the_point_looking_down():
    kin = ArmKinematics()
    q = view_pose_q(kin, (0.45, -0.30))
    with World(WorldConfig(robot_poses=(), home_q_rad=tuple(q))) as w:  # pybullet, not pinocchio, checks it
        T = w.camera_pose(DVS)
    assert T[:2, 3] == pytest.approx([0.45, -0.30], abs=1e-5)
    assert T[2, 3] == pytest.approx(0.6, abs=1e-4)
    assert np.degrees(np.arccos(-T[2, 2])) < 0.01
    with pytest.raises(ValueError, match="cannot be reached"):
        view_pose_q(kin, (1.1, 0.4))


def test_surround_hides_the_table_edge():
    kin = ArmKinematics()
    q = view_pose_q(kin, (0.65, -0.35))  # the DVS view reaches 0.19 m past the table's edge
    with World(WorldConfig(robot_poses=(), home_q_rad=tuple(q))) as w:
        before = {name: np.unique(w.render(name).reshape(-1, 3), axis=0) for name in (DVS, RGB)}
        add_table_surround(w)
        after = {name: np.unique(w.render(name).reshape(-1, 3), axis=0) for name in (DVS, RGB)}
    assert len(before[DVS]) > 1  # the edge is there without the surround
    for name in (DVS, RGB):
        assert after[name].tolist() == [[127, 127, 127]]  # the table's grey only


@pytest.fixture(scope="module")
def classical_run():
    """Classical mode, sudden start at 0.5 m/s, 1.5 s: the arm tracks for a second."""
    sc = builtin("sudden-start").with_overrides(mode="classical", speed_m_s=0.5)
    loop = ClosedLoop(sc)
    snaps = _run(loop, 1.5)
    loop.close()
    return snaps


def test_camera_holds_its_height_and_looks_down_while_tracking(classical_run):
    y = np.array([s.camera_poses[DVS][1, 3] for s in classical_run])
    assert y[0] - y[-1] > 0.2  # it did follow the robot
    for s in classical_run:
        T = s.camera_poses[DVS]
        assert T[2, 3] == pytest.approx(0.6, abs=2e-3)
        assert np.degrees(np.arccos(np.clip(-T[2, 2], -1, 1))) < 1.0


def test_frame_features_are_used_only_from_exposure_midpoint_plus_delay():
    """Each frame's features come into use at the first step at or after its exposure midpoint plus
    the pipeline's delay, never sooner; they are the extractor's output on that (blurred) frame, and
    trail the robot's true image position by its true image motion since the exposure midpoint."""
    sc = builtin("arm-still").with_settings(mode="classical")  # the arm is held (stage 1), frames still come
    loop = ClosedLoop(sc)
    cam = sc.frame_camera
    K, T = loop.world.intrinsics(RGB), loop.world.camera_pose(RGB)

    def true_px(t):
        st = sc.target.state_at(t)
        return project_points(K, T, np.array([[st.x_m, st.y_m, 0.06]]))[0][0]

    checked, prev = 0, None
    for s in _run(loop, 2.5):
        new_frame = s.rgb_time_s is not None and (prev is None or prev.rgb_time_s != s.rgb_time_s)
        if new_frame:
            ready = s.rgb_time_s + cam.delay_s
            assert ready - 1e-9 <= s.sim_time_s < ready + loop.dt_s  # not before it exists, not later than a step
            if s.classical is not None and 70 < true_px(s.sim_time_s)[0] < 250:
                assert np.array_equal(
                    s.classical.points_px, classical_features(s.rgb, loop.settings.classical).points_px
                )
                lag = true_px(s.sim_time_s) - s.classical.centre_px
                motion = true_px(s.sim_time_s) - true_px(s.rgb_time_s)
                assert np.linalg.norm(lag - motion) < 1.0 and np.linalg.norm(motion) > 1.0
                checked += 1
        prev = s
    loop.close()
    assert checked >= 10


def test_a_frame_source_never_commands_before_its_first_frame_plus_its_delay():
    cam_delay_s = 0.067
    sc = builtin("sudden-start").with_overrides(mode="classical", frame_delay_s=cam_delay_s, duration_s=0.7)
    loop = ClosedLoop(sc)
    first = None
    for s in _run(loop, 0.7):
        if np.any(s.twist_cmd):
            first = s
            break
    loop.close()
    assert first is not None and first.rgb_time_s is not None
    assert first.sim_time_s >= sc.frame_camera.exposure_s / 2 + cam_delay_s - 1e-9
    assert first.sim_time_s >= first.rgb_time_s + cam_delay_s - 1e-9


def test_no_features_means_zero_twist_and_a_still_camera():
    sc = builtin("sudden-start").with_overrides(mode="events")
    loop = ClosedLoop(sc)
    loop.force_stage(2)  # the robot rests: no events, no AVF
    snaps = _run(loop, 0.3)
    loop.close()
    assert all(s.s_px is None and not np.any(s.twist_cmd) for s in snaps)
    start, end = snaps[0].camera_poses[DVS][:3, 3], snaps[-1].camera_poses[DVS][:3, 3]
    assert np.linalg.norm(end - start) < 1e-4


def test_stage_1_holds_the_arm_exactly_still():
    loop = ClosedLoop(builtin("arm-still"))
    snaps = _run(loop, 0.5)
    loop.close()
    assert {s.stage for s in snaps} == {1}
    assert all(not np.any(s.qdot_applied) for s in snaps)
    assert snaps[-1].q == pytest.approx(snaps[0].q, abs=1e-9)


def test_settings_apply_at_the_next_step_and_forcing_is_kept():
    sc = builtin("sudden-start")
    loop = ClosedLoop(sc)
    loop.step()
    new = replace(loop.settings, lambda_per_s=5.0, stages=replace(loop.settings.stages, band_fixed_by_user=True))
    loop.apply(new)
    assert loop.snapshot.lambda_per_s == LoopSettings().lambda_per_s
    assert loop.step().lambda_per_s == 5.0
    loop.force_stage(3)
    s = loop.step()
    assert s.stage == 3 and s.stage_reason == "forced by user" and s.stage_forced and s.active_camera == RGB
    loop.apply(replace(loop.settings, lambda_classical_per_s=7.0))  # a slider move keeps the forced stage
    assert loop.step().stage == 3
    loop.apply(replace(loop.settings, forced_stage=None))
    s = loop.step()
    assert not s.stage_forced and s.stage_reason == "released by user"
    with pytest.raises(ValueError, match="LoopSettings"):
        loop.apply({"lambda_per_s": 3})
    loop.close()


def test_capture_sd_needs_features_then_stores_them():
    loop = ClosedLoop(builtin("arm-still"), sd={})
    loop.step()
    with pytest.raises(RuntimeError, match="no features to capture"):
        loop.capture_sd()
    snaps = _run(loop, 2.0)  # the robot is under the camera by now
    assert snaps[-1].pipeline_result.avf is not None
    got = loop.capture_sd(fresh_frame=True)
    assert set(got) == {DVS, RGB}
    assert loop.snapshot.s_d_px_by_source[DVS] == pytest.approx(snaps[-1].pipeline_result.avf.points_px)
    assert got[DVS].target_centre_px == pytest.approx(snaps[-1].target_px[DVS])
    loop.close()


def test_reset_starts_over_identically():
    loop = ClosedLoop(builtin("sudden-start"))
    a = [s.q for s in _run(loop, 1.0)]
    loop.reset()
    b = [s.q for s in _run(loop, 1.0)]
    loop.close()
    assert all(np.array_equal(x, y) for x, y in zip(a, b))


def test_two_robots_the_two_classes_follow_the_two_robots():
    """Figures 4–5: with τ1 between the robots' Δt (0.3 s and 0.9 s), class 0 (fast) transitions lie
    at the fast robot and class 1 (band) at the slow one (nearest true robot centre, ground truth)."""
    sc = builtin("two-robots")
    loop = ClosedLoop(sc)
    K = loop.world.intrinsics(DVS)
    nearest = {0: np.zeros(2, int), 1: np.zeros(2, int)}
    for s in _run(loop, sc.duration_s):
        res = s.pipeline_result
        uv, _ = project_points(K, s.camera_poses[DVS], np.column_stack((s.robot_poses[:, :2], np.full(2, 0.06))))
        for c in (0, 1):
            sel = res.classes == c
            if sel.any():
                xy = np.column_stack((res.transitions["x"][sel], res.transitions["y"][sel])).astype(float)
                idx = np.argmin(np.linalg.norm(xy[:, None, :] - uv[None], axis=2), axis=1)
                nearest[c] += np.bincount(idx, minlength=2)
    loop.close()
    assert nearest[0].sum() > 500 and nearest[1].sum() > 300
    assert nearest[0][0] / nearest[0].sum() > 0.97  # fast class ↔ robot 0 (0.3 m/s)
    assert nearest[1][1] / nearest[1].sum() > 0.97  # band class ↔ robot 1 (0.1 m/s)


def test_settings_validation_names_the_field():
    with pytest.raises(ValueError, match="LoopSettings.lambda_per_s"):
        LoopSettings(lambda_per_s=0.0)
    with pytest.raises(ValueError, match="LoopSettings.mode"):
        LoopSettings(mode="frames")
    with pytest.raises(ValueError, match="LoopSettings.stages must be a StageConfig"):
        LoopSettings(stages={"band_factor": 2.0})
