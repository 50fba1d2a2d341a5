"""The event benchmarks beside their named peers: the pipeline against dv-processing and tonic, and the event files.

- Pipeline: the whole chain (:class:`~evservo.pipeline.EventPipeline`) and its noise filter alone
  on a synthetic stream at ~2 Meps and on the real DVS128 recording, in 1 ms packets, beside
  dv-processing's ``BackgroundActivityNoiseFilter`` and tonic's ``denoise`` on the same events
  (the functions of :mod:`evservo.bench.pipeline`); events per CPU second and per wall
  second, per-packet latency p50/p99, and how many events each filter keeps.
- Event files: read/write speed of AEDAT 2.0, AEDAT4 and .npz on the real recording.

``p`` is a :class:`evservo.reproduce.params.BenchmarkParams` (or anything with its fields). The closed
loop's figures are in :mod:`evservo.bench.loop`. Figures are reported, never asserted.
"""

from __future__ import annotations

import time

import numpy as np


# ------------------------------------------------------------------------------- pipeline
def _packets(events, packet_us):
    from ..events import packets_by_time

    return list(packets_by_time(events, packet_us))


def run_filter(events: np.ndarray, packet_us: int, correlation_us: int) -> dict:
    """evservo's background-activity filter alone, per packet (after a warm-up that compiles it)."""
    from ..events import DVS128
    from ..pipeline.filters import BackgroundActivityFilter
    from .pipeline import _timed

    packets = _packets(events, packet_us)
    warm = BackgroundActivityFilter(DVS128, correlation_us)
    for pk in packets[:20]:
        warm.process(pk)
    filt = BackgroundActivityFilter(DVS128, correlation_us)
    kept = [0]

    def step(pk):
        kept[0] += filt.process(pk).shape[0]

    res = _timed(step, packets)
    res["kept"] = kept[0]
    return res


def dv_kept(events: np.ndarray, packet_us: int, correlation_us: int) -> int:
    """How many events dv-processing's filter keeps (untimed; same packets as the timed run)."""
    from datetime import timedelta

    import dv_processing as dv

    from ..events import DVS128

    filt = dv.noise.BackgroundActivityNoiseFilter((DVS128.width, DVS128.height), timedelta(microseconds=correlation_us))
    kept = 0
    for pk in _packets(events, packet_us):
        store = dv.EventStore()
        for t, x, y, pol in zip(pk["t"].tolist(), pk["x"].tolist(), pk["y"].tolist(), pk["p"].tolist()):
            store.push_back(t, x, y, bool(pol))
        filt.accept(store)
        kept += filt.generateEvents().size()
    return kept


def _figures(label: str, n: int, res: dict, duration_s: float) -> dict:
    return {
        "implementation": label,
        "events": n,
        "duration_s": duration_s,
        "meps_cpu": n / res["cpu_s"] / 1e6,
        "meps_wall": n / res["wall_s"] / 1e6,
        "p50_us": res["p50_us"],
        "p99_us": res["p99_us"],
        "cpu_p50_us": res["cpu_p50_us"],
        "cpu_p99_us": res["cpu_p99_us"],
        "packets": res["packets"],
        "one_call": res["packets"] == 1,
        "cpu_s": res["cpu_s"],
        "kept": res.get("kept"),
        "busy_percent": 100.0 * res["cpu_s"] / duration_s if duration_s > 0 else None,
    }


def _span_s(events) -> float:
    return (int(events["t"][-1]) - int(events["t"][0])) * 1e-6 if events.size else 0.0


def compare_on(name: str, events: np.ndarray, p, reference_s: float, tonic_s: float) -> dict:
    """The chain and our filter against dv-processing (on the first ``reference_s``) and tonic (``tonic_s``)."""
    from ..pipeline.config import PipelineConfig
    from .pipeline import _slice, run_chain, run_dv, run_tonic

    cfg = PipelineConfig()
    corr = cfg.filter.correlation_time_us
    whole = _figures("evservo chain", events.size, run_chain(events, p.packet_us, cfg), _span_s(events))
    comparisons = []
    for ref_name, seconds, reference in (
        ("dv-processing BA filter", reference_s, lambda ev: run_dv(ev, p.packet_us, corr)),
        ("tonic denoise", tonic_s, lambda ev: run_tonic(ev, corr)),
    ):
        part = _slice(events, seconds)
        span = _span_s(part)
        ref = _figures(ref_name, part.size, reference(part), span)
        if ref_name.startswith("dv"):
            ref["kept"] = dv_kept(part, p.packet_us, corr)
        else:
            import tonic.functional as tf

            ref["kept"] = int(tf.denoise_numpy(part, filter_time=corr).shape[0])
        chain = _figures("evservo chain", part.size, run_chain(part, p.packet_us, cfg), span)
        filt = _figures("evservo filter", part.size, run_filter(part, p.packet_us, corr), span)
        comparisons.append(
            {
                "reference": ref_name,
                "slice_s": span,
                "events": int(part.size),
                "rows": [chain, filt, ref],
                "chain_over_reference": ref["cpu_s"] / chain["cpu_s"],
                "filter_over_reference": ref["cpu_s"] / filt["cpu_s"],
            }
        )
    return {
        "stream": name,
        "events": int(events.size),
        "duration_s": _span_s(events),
        "rate_meps": events.size / max(_span_s(events), 1e-9) / 1e6,
        "whole": whole,
        "correlation_us": corr,
        "packet_us": p.packet_us,
        "comparisons": comparisons,
    }


def pipeline_figures(p) -> dict:
    from .pipeline import RECORDING, synthetic_scene

    t0 = time.perf_counter()
    synthetic = synthetic_scene(p.synthetic_seconds, p.synthetic_rate_meps, 0)
    out = {
        "synthetic_generation_s": time.perf_counter() - t0,
        "streams": [compare_on("synthetic", synthetic, p, p.reference_seconds, p.tonic_seconds)],
    }
    del synthetic
    if RECORDING.is_file():
        from ..io import read_aedat2

        real = read_aedat2(RECORDING)
        out["streams"].append(compare_on(f"real {RECORDING.name}", real, p, 1e9, 1e9))
    else:
        out["real_skipped"] = f"{RECORDING} not found"
    return out


# ------------------------------------------------------------------------------------ io
def io_figures(p) -> dict:
    from .io import RECORDING, measure_io

    if not RECORDING.is_file():
        return {"skipped": f"{RECORDING} not found"}
    n, rows = measure_io(RECORDING, p.io_repeat)
    return {
        "events": n,
        "repeat": p.io_repeat,
        "rows": [
            {"operation": op, "ms": 1e3 * s, "meps": n / s / 1e6, "file_kib": size / 1024} for op, s, size in rows
        ],
    }
