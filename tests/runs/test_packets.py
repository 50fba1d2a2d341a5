"""Packets on the recording's clock with long gaps skipped: time and memory follow the events,
never the time span (a gap of an hour, a timestamp of 2⁶² µs, a hundred 32-bit wraps)."""

from __future__ import annotations

import struct
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evservo.events import DVS128, EVENT_DTYPE
from evservo.io import write_events
from evservo.runs.packets import MAX_ABS_TIME_US, iter_packets, packet_plan, plan_for_times
from evservo.runs.replay import ReplayConfig, replay, summary_dict

pytestmark = pytest.mark.timeout(120)  # a hang is a failure, not a stuck CI job


def events_at(times) -> np.ndarray:
    ev = np.zeros(len(times), EVENT_DTYPE)
    ev["t"] = times
    ev["x"] = np.arange(len(times)) % 128
    ev["p"] = np.arange(len(times)) % 2
    return ev


def test_a_plan_runs_busy_packets_and_at_most_quiet_packets_after_each():
    k, start, stop = packet_plan(np.array([0, 0, 1, 5, 1000, 1000, 1001]), quiet_packets=2)
    assert k.tolist() == [0, 1, 2, 3, 5, 6, 7, 1000, 1001]
    assert [b - a for a, b in zip(start, stop)] == [2, 1, 0, 0, 1, 0, 0, 2, 1]
    assert stop[-1] == 7 and start[0] == 0


@pytest.mark.parametrize("gap_us", [4000 * 10**6, 2**62 - 100])
def test_a_gap_of_any_length_is_a_few_quiet_packets_in_bounded_memory(gap_us):
    ev = events_at([10, 20, 10 + gap_us, 10 + gap_us + 5])
    tracemalloc.start()
    packets = list(iter_packets(iter([ev[:1], ev[1:3], ev[3:]]), 1000, max_quiet_us=50_000))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert len(packets) == 1 + 50 + 1  # the busy packet, 50 quiet ones, the busy one after the gap
    assert packets[-1][0] == gap_us // 1000 and packets[-1][2] == 10 + (gap_us // 1000 + 1) * 1000
    assert sum(p.size for _, p, _ in packets) == 4
    assert peak < 2**20  # bytes: a few arrays of a few events, not one entry per µs or per packet


def test_timestamps_past_2_to_the_62_are_a_clear_error():
    with pytest.raises(ValueError, match=r"recording.npz: a timestamp of .* beyond 2\*\*62 µs .* corrupt"):
        list(iter_packets(iter([events_at([-5, MAX_ABS_TIME_US])]), 1000, where="recording.npz"))
    with pytest.raises(ValueError, match="beyond 2"):
        plan_for_times(events_at([0, 2**63 - 1])["t"], 1000)


@given(
    gaps=st.lists(st.one_of(st.integers(0, 50), st.integers(10**6, 10**12)), min_size=1, max_size=40),
    cuts=st.lists(st.integers(1, 12), max_size=6),
    packet_us=st.integers(1, 3000),
    quiet_us=st.integers(0, 20_000),
)
@settings(max_examples=80, deadline=None)
def test_chunking_changes_nothing_even_across_skipped_gaps(gaps, cuts, packet_us, quiet_us):
    ev = events_at(1000 + np.cumsum(gaps))
    idx = np.cumsum(cuts)
    chunks = np.split(ev, idx[idx < ev.size])
    got = list(iter_packets(iter(chunks), packet_us, quiet_us))
    t0, k, start, stop = plan_for_times(ev["t"], packet_us, quiet_us)
    assert [g[0] for g in got] == k.tolist()
    assert all(np.array_equal(p, ev[a:b]) for (_, p, _), a, b in zip(got, start, stop))
    assert [g[2] for g in got] == [t0 + (int(kk) + 1) * packet_us for kk in k]
    assert len(got) <= ev.size * (quiet_us // packet_us + 1)  # proportional to the events


def aedat2_with_fake_wraps(path, n_wraps: int):
    """Raw 32-bit timestamps jumping high, low, high, …: each drop reads as one 32-bit wrap (71.6 min)."""
    raw = [0xFFFF_FFF0 if i % 2 == 0 else 0x10 for i in range(2 * n_wraps)]
    head = b"#!AER-DAT2.0\r\n# AEChip: ch.unizh.ini.jaer.chip.retina.DVS128\r\n"
    path.write_bytes(head + b"".join(struct.pack(">II", (i % 100) << 1, t) for i, t in enumerate(raw)))
    return path


def test_replay_of_a_file_with_fake_wraps_and_an_hour_long_gap_finishes(tmp_path):
    path = aedat2_with_fake_wraps(tmp_path / "wraps.aedat", 20)
    result = replay(path, replay_config=ReplayConfig(max_quiet_us=100_000), progress=False)
    s = summary_dict(result)
    assert s["events_read"] == 40
    assert s["n_windows"] <= 40 * 2  # a busy window and the quiet one after it, per event
    assert s["quiet_skipped_s"] == pytest.approx(19 * 2**32 / 1e6, abs=10)  # 19 × 71.6 min, skipped
    gap = tmp_path / "gap.npz"
    write_events(gap, events_at([0, 1, 4000 * 10**6, 4000 * 10**6 + 1]), DVS128)
    s = summary_dict(replay(gap, progress=False))
    assert s["events_read"] == 4 and s["quiet_skipped_s"] == pytest.approx(4000 - 1.0, abs=0.01)


def test_the_apps_replay_loop_skips_long_gaps_too(tmp_path):
    from evservo.loop import LoopSettings
    from evservo_app.logic.replay_source import Recording, ReplayLoop

    ev = events_at([0, 1, 2**62 - 1, 2**62])
    loop = ReplayLoop(Recording("gap", tmp_path / "gap.npz", "npz", DVS128, ev), LoopSettings(), packet_us=5000)
    assert loop.n_packets == 1 + 1_000_000 // 5000 + 1
    snaps = [loop.step() for _ in range(loop.n_packets)]
    assert snaps[-1].replay_events_done == 4 and snaps[-1].sim_time_s == pytest.approx((2**62 // 5000 + 1) * 5e-3)
