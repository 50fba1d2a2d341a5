"""evservo: event-based visual servoing, the headless core.

What a script needs is here, loaded on first use (``import evservo`` stays light)::

    import evservo
    result = evservo.run_scenario(evservo.load_scenario("sudden-start"))
    print(result.summary["max_error_px"])

The loop runs world → sensor → pipeline → control → world; the folders follow it:
``world`` (pybullet scene, cameras, paths), ``sensor`` (DVS128 model), ``pipeline`` (filter →
transitions → classes → clusters → AVF), ``control`` (IBVS, arm, stages, s_d), ``loop`` (the
closed loop, its settings and scenarios), ``io`` (event files), ``runs`` (headless runs, replay,
plots), ``reproduce`` (the paper's experiments), ``bench`` (benchmarks), ``cli``. The core never
imports viser or the app (:mod:`evservo_app`).
"""

from ._lazy import lazy_exports
from .events import DVS128, EVENT_DTYPE, OFF, ON, SensorSize, make_events, packets_by_time, validate_events

__version__ = "0.1.0"

_getattr, _dir, _lazy_names = lazy_exports(
    __name__,
    {
        "ClosedLoop": ".loop",
        "LoopSettings": ".loop",
        "Scenario": ".loop",
        "Snapshot": ".loop",
        "BUILTIN": ".loop",
        "load_scenario": ".loop",
        "run_scenario": ".runs",
        "RunResult": ".runs",
        "replay": ".runs.replay",
        "EventPipeline": ".pipeline",
        "PipelineConfig": ".pipeline",
        "PipelineResult": ".pipeline",
        "DVSSensor": ".sensor",
        "SensorConfig": ".sensor",
        "open_events": ".io",
        "write_events": ".io",
    },
)
__getattr__ = _getattr
__all__ = [
    "DVS128",
    "EVENT_DTYPE",
    "OFF",
    "ON",
    "SensorSize",
    "make_events",
    "packets_by_time",
    "validate_events",
    *_lazy_names,
]


def __dir__() -> list[str]:
    return sorted(__all__)
