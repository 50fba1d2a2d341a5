"""The stage machine on hand-made pipeline results (no simulation)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evservo.control.stages import StageConfig, StageMachine


@dataclass(frozen=True)
class FakeResult:
    """The four attributes the machine reads from a PipelineResult."""

    histogram_flat: bool
    tau_b_us: float | None
    classes: np.ndarray
    avf: object | None


def moving(tau_b_us=10_000.0, n_band=50, avf=True) -> FakeResult:
    """The robot moves relative to the camera: dominant τ_b, many in-band transitions, an AVF."""
    return FakeResult(False, tau_b_us, np.array([1] * n_band + [0, 2]), object() if avf else None)


def still() -> FakeResult:
    """No relative motion: flat histogram, no transitions, no AVF."""
    return FakeResult(True, None, np.zeros(0, dtype=int), None)


DT = 0.005  # one packet every 5 ms


def run(machine, results, t0=0.0, classical=True):
    out = []
    for i, r in enumerate(results):
        out.append(machine.update(t0 + i * DT, r, classical))
    return out


def test_flat_histogram_keeps_stage_1_and_places_no_band():
    m = StageMachine(StageConfig())
    decisions = run(m, [still()] * 100)
    assert {d.stage for d in decisions} == {1}
    assert all(d.band is None for d in decisions)
    assert "arm still" in decisions[-1].reason


def test_band_placed_around_tau_b_then_valid_avf_enters_stage_2():
    m = StageMachine(StageConfig(band_factor=3.0))
    d0 = m.update(0.0, moving(tau_b_us=12_000), True)
    assert d0.stage == 1  # the AVF was computed with the old band: wait one packet
    assert d0.band == (4000, 36000)
    d1 = m.update(DT, moving(tau_b_us=12_000), True)
    assert d1.stage == 2 and d1.switched
    assert d1.band == (4000, 36000)
    assert "AVF valid" in d1.reason and "12.0 ms" in d1.reason


def test_band_moves_only_when_tau_b_leaves_its_centre_region():
    m = StageMachine(StageConfig(band_factor=4.0))
    m.update(0.0, moving(tau_b_us=10_000, avf=False), True)
    assert m.update(DT, moving(tau_b_us=15_000, avf=False), True).band == (2500, 40000)  # 1.5 < sqrt(4)
    assert m.update(2 * DT, moving(tau_b_us=30_000, avf=False), True).band == (7500, 120000)  # 3 > sqrt(4)


def test_band_fixed_by_user_is_left_alone_and_avf_switches_at_once():
    m = StageMachine(StageConfig(band_fixed_by_user=True))
    d = m.update(0.0, moving(), True)
    assert d.stage == 2 and d.band is None


def test_lost_for_the_hold_time_switches_to_classical_with_reason():
    cfg = StageConfig(lost_hold_s=0.2)
    m = StageMachine(cfg)
    run(m, [moving()] * 2)
    assert m.stage == 2
    t0 = 2 * DT
    # lost for 0.15 s, then found again: no switch, the timer restarts
    run(m, [still()] * 30 + [moving()], t0=t0)
    assert m.stage == 2
    t1 = t0 + 31 * DT
    decisions = run(m, [still()] * 45, t0=t1)
    stages = [d.stage for d in decisions]
    k = stages.index(3)
    assert k == 40  # 40 packets × 5 ms = 0.20 s after the first lost one
    assert decisions[k].reason == "AVF lost for 0.20 s (histogram flat)"
    assert decisions[k].switched and not decisions[k + 1].switched


def test_too_few_in_band_transitions_count_as_lost():
    cfg = StageConfig(min_band_transitions=10, band_window_s=0.05, lost_hold_s=0.1)
    m = StageMachine(cfg)
    run(m, [moving()] * 2)
    # 2 in-band transitions per 5 ms packet: 20 per 50 ms window -> enough
    run(m, [moving(n_band=2)] * 40, t0=0.1)
    assert m.stage == 2
    # 0 per packet: the window empties after 50 ms, then 0.1 s of hold
    decisions = run(m, [moving(n_band=0)] * 40, t0=0.3)
    assert decisions[-1].stage == 3
    assert "in-band transitions < 10 in 0.05 s" in decisions[-1].reason


def test_events_mode_never_goes_to_stage_3():
    m = StageMachine(StageConfig(), mode="events")
    decisions = run(m, [moving()] * 3 + [still()] * 400)
    assert decisions[-1].stage == 2
    assert 3 not in {d.stage for d in decisions}


def test_classical_mode_is_stage_3_from_the_start_and_stays():
    m = StageMachine(StageConfig(), mode="classical")
    decisions = run(m, [moving()] * 50 + [still()] * 50)
    assert {d.stage for d in decisions} == {3}
    assert "classical" in decisions[0].reason
    assert m.needs_classical


def test_force_pins_a_stage_and_release_resumes():
    m = StageMachine(StageConfig(lost_hold_s=0.1))
    m.force(2)
    d = m.update(0.0, still(), True)
    assert d.stage == 2 and d.forced and d.reason == "forced by user"
    decisions = run(m, [still()] * 100, t0=DT)
    assert {x.stage for x in decisions} == {2}  # pinned despite the lost AVF
    m.force(None)
    assert m.reason == "released by user" and m.stage == 2
    decisions = run(m, [still()] * 30, t0=1.0)
    assert decisions[-1].stage == 3


def test_force_rejects_a_bad_stage():
    with pytest.raises(ValueError, match="force"):
        StageMachine().force(4)


def test_without_reacquire_stage_3_is_final_as_in_the_paper():
    m = StageMachine(StageConfig())
    run(m, [moving()] * 2 + [still()] * 50)
    assert m.stage == 3
    decisions = run(m, [moving()] * 50, t0=1.0, classical=False)
    assert {d.stage for d in decisions} == {3}


def test_reacquire_returns_to_stage_2_and_can_be_disabled():
    for reacquire, expected in ((True, 2), (False, 3)):
        m = StageMachine(StageConfig(reacquire=reacquire, reacquire_hold_s=0.05))
        m.force(3)
        m.force(None)
        decisions = run(m, [moving()] * 12)
        assert decisions[-1].stage == expected
        if reacquire:
            assert decisions[-1].reason.startswith("AVF reacquired")


def test_no_classical_features_with_a_valid_avf_goes_back_to_stage_2():
    m = StageMachine(StageConfig(reacquire=True))
    m.force(3)
    m.force(None)
    d = m.update(0.0, moving(), classical_available=False)
    assert d.stage == 2 and "frame camera has no features" in d.reason


def test_needs_classical_while_the_avf_is_being_lost():
    m = StageMachine(StageConfig(lost_hold_s=0.2))
    run(m, [moving()] * 2)
    assert not m.needs_classical
    m.update(0.02, still(), True)
    assert m.needs_classical and m.stage == 2


def test_mode_change_moves_the_stage():
    m = StageMachine(StageConfig())
    m.reconfigure(StageConfig(), "classical")
    assert m.stage == 3 and m.reason == "mode set to classical"
    m.reconfigure(StageConfig(), "events")
    assert m.stage == 2
    with pytest.raises(ValueError, match="mode must be one of"):
        StageMachine(StageConfig(), mode="frames")


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"band_factor": 1.0}, "band_factor"),
        ({"lost_hold_s": -1.0}, "lost_hold_s"),
        ({"min_band_transitions": -2}, "min_band_transitions"),
    ],
)
def test_config_errors_name_the_parameter(kwargs, key):
    with pytest.raises(ValueError, match=f"StageConfig.{key}"):
        StageConfig(**kwargs)


results = st.builds(
    FakeResult,
    histogram_flat=st.booleans(),
    tau_b_us=st.one_of(st.none(), st.floats(200, 2e6)),
    classes=st.lists(st.integers(0, 2), max_size=30).map(np.array),
    avf=st.one_of(st.none(), st.just(object())),
)


@settings(max_examples=150, deadline=None)
@given(
    seq=st.lists(st.tuples(results, st.booleans()), max_size=120), mode=st.sampled_from(["auto", "events", "classical"])
)
def test_properties_on_random_result_streams(seq, mode):
    """Stage 3 only in auto/classical; classical mode is always 3; 2→3 only after lost_hold_s of
    uninterrupted loss (loss judged here independently: flat histogram or no AVF; N = 0)."""
    cfg = StageConfig(min_band_transitions=0, lost_hold_s=0.05)
    m = StageMachine(cfg, mode)
    lost_since = None
    prev = m.stage
    for i, (r, classical) in enumerate(seq):
        t = i * DT
        lost = r.histogram_flat or r.avf is None
        lost_since = (t if lost_since is None else lost_since) if lost else None
        d = m.update(t, r, classical)
        assert d.stage in (1, 2, 3)
        if mode == "classical":
            assert d.stage == 3
        if mode == "events":
            assert d.stage != 3
        if prev == 2 and d.stage == 3:
            assert lost_since is not None and t - lost_since >= cfg.lost_hold_s - 1e-9
        if prev == 1 and d.stage == 2:
            assert not r.histogram_flat and r.avf is not None
        if d.band is not None:
            assert 0 < d.band[0] < d.band[1]
        prev = d.stage


@dataclass(frozen=True)
class FakeTracked:
    points_px: object | None
    tracked_id: int = 7


def test_with_the_tracker_as_source_stage_2_comes_with_a_supported_cluster_and_goes_without_it():
    """Stage 1 → 2 as soon as the tracker has a cluster (no band, no transitions needed); stage 2 → 3
    (auto) once it has had none for lost_hold_s."""
    m = StageMachine(StageConfig(lost_hold_s=0.1), mode="auto", source="tracker")
    quiet = type(
        "R",
        (),
        {
            "histogram_flat": True,
            "tau_b_us": None,
            "classes": np.zeros(0, int),
            "avf": None,
            "tracker": FakeTracked(None),
        },
    )()
    tracked = type(
        "R",
        (),
        {
            "histogram_flat": True,
            "tau_b_us": None,
            "classes": np.zeros(0, int),
            "avf": None,
            "tracker": FakeTracked(np.zeros((4, 2))),
        },
    )()
    assert m.update(0.0, quiet, True).stage == 1
    d = m.update(DT, tracked, True)
    assert d.stage == 2 and d.band is None and "tracker" in d.reason
    stages = [d.stage for d in run(m, [quiet] * 30, t0=2 * DT)]
    assert stages[: int(0.1 / DT)] == [2] * int(0.1 / DT) and stages[-1] == 3
    with pytest.raises(ValueError, match="source must be one of"):
        StageMachine(StageConfig(), source="optical-flow")
