"""The chain: packet-boundary independence, bad input, reconfiguring between packets, empty packets."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synthetic import TwoToneObject, noise_events, stream

from evservo.events import DVS128, empty_events, packets_by_time, split_at
from evservo.pipeline import (
    CLUSTER_DTYPE,
    TRANSITION_DTYPE,
    ClassifyConfig,
    ClusterConfig,
    EventPipeline,
    FilterConfig,
    PipelineConfig,
    PipelineResult,
)

T_END = 160_000
OBJ = TwoToneObject((10.0, 60.5), 0.3, speed_px_s=400.0, length_px=24.0, width_px=10.0)
EVENTS = stream(OBJ.events(DVS128, T_END), noise_events(DVS128, 2.0, 0, T_END, seed=7), seed=7)
CONFIG = PipelineConfig(classify=ClassifyConfig(10_000, 100_000), cluster=ClusterConfig(lifetime_us=20_000))


def _run_packets(config: PipelineConfig, packets) -> tuple[list[PipelineResult], PipelineResult]:
    pipe = EventPipeline(config)
    results = [pipe.process(p) for p in packets]
    return results, pipe.flush(t_end_us=T_END)


def _joined(results, name):
    return np.concatenate([getattr(r, name) for r in results])


@pytest.mark.parametrize("kind", ["background_activity", "median", "none"])
@settings(max_examples=8, deadline=None)
@given(cuts=st.lists(st.integers(0, EVENTS.size), max_size=12))
def test_results_do_not_depend_on_packet_boundaries(kind, cuts):
    config = replace(CONFIG, filter=FilterConfig(kind=kind))
    whole, whole_end = _run_packets(config, [EVENTS])
    cut, cut_end = _run_packets(config, split_at(EVENTS, sorted(cuts)))
    for name in ("filtered", "transitions", "classes", "cluster_ids"):
        assert np.array_equal(_joined(whole + [whole_end], name), _joined(cut + [cut_end], name)), name
    assert np.array_equal(whole_end.clusters, cut_end.clusters)
    assert _joined(whole + [whole_end], "transitions").size > 500


def test_result_fields_are_consistent():
    pipe = EventPipeline(CONFIG)
    for packet in packets_by_time(EVENTS, 2000):
        res = pipe.process(packet)
        assert res.events is packet
        assert res.transitions.dtype == TRANSITION_DTYPE and res.clusters.dtype == CLUSTER_DTYPE
        assert res.classes.shape == res.cluster_ids.shape == res.transitions.shape
        assert res.class_counts.sum() == res.transitions.size
        assert (res.n_fast, res.n_band, res.n_slow) == tuple(np.bincount(res.classes, minlength=3))
        assert res.histogram_counts.size + 1 == res.histogram_edges_us.size
        assert (res.tau_b_us is None) == res.histogram_flat
        assert res.t_us == int(packet["t"][-1])
    assert pipe.label_map.shape == (3, DVS128.height, DVS128.width) and pipe.label_map.dtype == np.int32
    assert res.avf is not None  # the object crosses the view: features come out


def test_bad_events_are_refused_by_the_chain():
    pipe = EventPipeline(CONFIG)
    backwards = EVENTS[:10][::-1].copy()
    with pytest.raises(ValueError, match="sorted"):
        pipe.process(backwards)
    outside = EVENTS[:10].copy()
    outside["x"][3] = DVS128.width
    with pytest.raises(ValueError, match="'x'.*0..127"):
        pipe.process(outside)
    with pytest.raises(ValueError, match="EVENT_DTYPE"):
        pipe.process(np.zeros(4, dtype=[("t", "<i8"), ("x", "<i2"), ("y", "<i2"), ("p", "i1")]))
    with pytest.raises(ValueError, match="EVENT_DTYPE"):
        pipe.process([(0, 1, 1, 1)])
    pipe.process(EVENTS[100:200])
    with pytest.raises(ValueError, match="sorted across packets"):
        pipe.process(EVENTS[:50])
    with pytest.raises(ValueError, match="t_end_us"):
        pipe.process(EVENTS[200:300], t_end_us=int(EVENTS["t"][250]))


@pytest.mark.parametrize(
    "change, name",
    [
        (lambda c: replace(c, classify=ClassifyConfig(tau1_us=5000, tau2_us=5000)), "tau1_us"),
        (lambda c: replace(c, cluster=ClusterConfig(eps_us=0)), "eps_us"),
        (lambda c: replace(c, cluster=ClusterConfig(r_px=-2.0)), "r_px"),
    ],
)
def test_bad_parameters_name_themselves(change, name):
    with pytest.raises(ValueError, match=name):
        EventPipeline(change(CONFIG))


def test_reconfiguring_tau_changes_only_later_classes():
    packets = list(packets_by_time(EVENTS, 1000))
    k = len(packets) // 2
    before, after = ClassifyConfig(10_000, 100_000), ClassifyConfig(40_000, 60_000)
    ref, _ = _run_packets(replace(CONFIG, classify=before), packets)
    pipe = EventPipeline(replace(CONFIG, classify=before))
    got = [pipe.process(p) for p in packets[:k]]
    pipe.reconfigure(replace(CONFIG, classify=after))
    got += [pipe.process(p) for p in packets[k:]]
    for r, g in zip(ref[:k], got[:k]):
        assert np.array_equal(r.classes, g.classes)
    later_dt = _joined(got[k:], "transitions")["dt"]
    want = np.where(later_dt < after.tau1_us, 0, np.where(later_dt <= after.tau2_us, 1, 2))
    assert np.array_equal(_joined(got[k:], "classes"), want)
    assert np.array_equal(_joined(ref, "transitions"), _joined(got, "transitions"))  # transitions do not care
    assert not np.array_equal(_joined(ref[k:], "classes"), want)  # the change did change something


def test_switching_filter_kind_loses_no_held_back_events():
    packets = list(packets_by_time(EVENTS, 1000))
    k = len(packets) // 2
    pipe = EventPipeline(replace(CONFIG, filter=FilterConfig(kind="median")))
    first = [pipe.process(p) for p in packets[:k]]
    pipe.reconfigure(replace(CONFIG, filter=FilterConfig(kind="none")))
    second = [pipe.process(p) for p in packets[k:]]
    reference = EventPipeline(replace(CONFIG, filter=FilterConfig(kind="median")))
    ref = [reference.process(p) for p in packets[:k]] + [reference.flush()]
    split = int(np.searchsorted(EVENTS["t"], packets[k]["t"][0]))
    want = np.concatenate([_joined(ref, "filtered"), EVENTS[split:]])
    assert np.array_equal(_joined(first + second, "filtered"), want)


def test_empty_packets_keep_the_avf_until_its_window_has_passed():
    pipe = EventPipeline(CONFIG)
    cut = int(np.searchsorted(EVENTS["t"], 120_000))
    last = pipe.process(EVENTS[:cut], t_end_us=120_000)
    assert last.avf is not None
    window = CONFIG.feature.window_us
    quiet = pipe.process(empty_events(), t_end_us=120_000 + window // 5)
    assert quiet.avf is not None and quiet.t_us == 120_000 + window // 5 and quiet.transitions.size == 0
    assert quiet.avf.cluster_id == last.avf.cluster_id
    assert quiet.avf.n_on_off + quiet.avf.n_off_on < last.avf.n_on_off + last.avf.n_off_on  # the oldest aged out
    gone = pipe.process(empty_events(), t_end_us=120_000 + window + 1)
    assert gone.avf is None
    assert pipe.process(empty_events()).t_us == 120_000 + window + 1  # no t_end: the clock stays


def test_changing_the_tracked_class_refills_the_feature_window():
    packets = list(packets_by_time(EVENTS, 1000))
    pipe = EventPipeline(CONFIG)
    assert [pipe.process(p) for p in packets[:70]][-1].avf is not None
    pipe.reconfigure(replace(CONFIG, feature=replace(CONFIG.feature, tracked_class=2)))  # slow: nothing there
    assert all(pipe.process(p).avf is None for p in packets[70:80])
    pipe.reconfigure(CONFIG)  # back to the band: its member window starts empty and refills
    again = [pipe.process(p).avf for p in packets[80:110]]
    assert again[0] is None and again[-1] is not None


def test_reset_starts_afresh():
    pipe = EventPipeline(CONFIG)
    a = [pipe.process(p) for p in packets_by_time(EVENTS, 5000)]
    pipe.reset()
    b = [pipe.process(p) for p in packets_by_time(EVENTS, 5000)]
    assert np.array_equal(_joined(a, "transitions"), _joined(b, "transitions"))
    assert not np.array_equal(_joined(a, "cluster_ids"), _joined(b, "cluster_ids"))  # ids never reused


def test_bench_dispatcher_knows_the_pipeline_benchmark():
    from evservo.bench import build_parser

    args = build_parser().parse_args(["pipeline", "--seconds", "1"])
    assert args.benchmark == "pipeline" and args.seconds == 1.0
