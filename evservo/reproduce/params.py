"""What each experiment of ``evservo reproduce`` runs: the full parameter set and the ``--quick`` one.

Every experiment reads its own frozen dataclass here, so the report can state the parameters
it ran with (they go to ``results.json`` under ``params``). Times in s, speeds in m/s,
accelerations in m/s², gains in 1/s, windows in µs.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

from ..runs.gains import DEFAULT_RULE, check_rule
from ..runs.stability import DEFAULT_STABILITY


@dataclass(frozen=True)
class SuddenStartParams:
    """The sudden start (issue section 4) and the λ sweep that picks each mode's gain.

    ``speeds_m_s`` × ``accels_m_s2`` × modes, ``duration_s`` simulated each. The sweep runs at
    ``sweep_speed_m_s`` / ``sweep_accel_m_s2`` over ``sweep_lambdas_per_s``; stable = never lost
    and not oscillating (``stability_rule`` "oscillation", default) or at most ``max_reversals`` reversals
    of the camera's velocity (``stability_rule`` "reversals", the old rule): :mod:`evservo.runs.gains`.
    """

    speeds_m_s: tuple[float, ...]
    accels_m_s2: tuple[float, ...]
    duration_s: float
    sweep_lambdas_per_s: tuple[float, ...]
    sweep_speed_m_s: float = 0.3
    sweep_accel_m_s2: float = 5.0
    max_reversals: int = 4
    stability_rule: str = DEFAULT_RULE

    def __post_init__(self) -> None:
        check_rule(self.stability_rule)


@dataclass(frozen=True)
class CrossoverParams:
    """When events win: sudden starts over ``speeds_m_s`` × ``accels_m_s2`` × ``tops`` × the event sources
    and the frame camera under each of ``frame_configs`` ((label, frame rate Hz, delay s from exposure
    midpoint to features) or None for the model's default), × ``seeds``, each run ``duration_s`` past
    the onset. Gains: each configuration's λ sweep over ``gains_per_s`` and the seeds at
    ``sweep_speed_m_s`` / ``sweep_accel_m_s2`` (0.3 m/s, 5 m/s²: the sweep that set the shipped defaults,
    scripts/sweep_lambda.py), each run ``sweep_duration_s`` past the onset (through the
    stop), the rule of :mod:`evservo.runs.gains` named by ``stability_rule`` (``max_reversals`` for the
    old rule)."""

    speeds_m_s: tuple[float, ...]
    accels_m_s2: tuple[float, ...]
    tops: tuple[str, ...]
    frame_configs: tuple[tuple[str, float, float | None], ...]
    seeds: tuple[int, ...]
    duration_s: float
    gains_per_s: tuple[float, ...]
    sweep_speed_m_s: float = 0.3
    sweep_accel_m_s2: float = 5.0
    sweep_duration_s: float = 2.5
    max_reversals: int = 4
    stability_rule: str = DEFAULT_RULE

    def __post_init__(self) -> None:
        check_rule(self.stability_rule)


FRAME_30_MS = 1000.0 / 30.0
FRAME_CONFIGS = (
    ("30 fps, model (20.5 ms)", 30.0, None),
    ("30 fps, 1 frame", 30.0, FRAME_30_MS / 1000.0),
    ("30 fps, 2 frames", 30.0, 2 * FRAME_30_MS / 1000.0),
    ("30 fps, 3 frames", 30.0, 3 * FRAME_30_MS / 1000.0),
    ("60 fps, 1 frame", 60.0, 1.0 / 60.0),
)
"""The frame pipelines of the map: the model's default and 1, 2, 3 frame periods of delay at 30 fps, and
one at 60 fps (exposure 10 ms in each: the model's)."""


@dataclass(frozen=True)
class Figs45Params:
    """Two robots under the still arm: ``window_us`` per 'frame' of figure 5; ``image_window_us``
    accumulated for the event images of figure 4."""

    duration_s: float = 2.2
    window_us: int = 40_000
    image_window_us: int = 200_000


@dataclass(frozen=True)
class Fig8Params:
    """Δt histograms of a sudden start in ``auto`` mode at ``speed_m_s`` for ``duration_s``."""

    speed_m_s: float
    duration_s: float


@dataclass(frozen=True)
class Fig10Params:
    """The arm held still while the robot crosses: ``frames`` event images of ``frame_window_us``."""

    duration_s: float
    frames: int = 6
    frame_window_us: int = 40_000


@dataclass(frozen=True)
class RealRecordingParams:
    """Replay of the DVS128 recordings: files by name in ``../shared/data/dvs128/``, the band
    (a hand-moved pen wants τ1 = 5 ms, τ2 = 60 ms, as ``evservo replay`` documents) and the window."""

    files: tuple[str, ...]
    tau1_us: int = 5_000
    tau2_us: int = 60_000
    window_us: int = 100_000


@dataclass(frozen=True)
class BenchmarkParams:
    """Benchmarks: synthetic stream length and rate, slices for dv-processing and tonic, packet
    length; closed-loop runs for the real-time factor; the simulated length of the RSS run."""

    synthetic_seconds: float
    synthetic_rate_meps: float = 2.0
    reference_seconds: float = 1.0
    tonic_seconds: float = 0.25
    packet_us: int = 1000
    rtf_duration_s: float = 3.0
    rss_duration_s: float = 60.0
    io_repeat: int = 3


@dataclass(frozen=True)
class Params:
    quick: bool
    sudden_start: SuddenStartParams
    crossover: CrossoverParams
    figs45: Figs45Params
    fig8: Fig8Params
    fig10: Fig10Params
    real_recording: RealRecordingParams
    benchmarks: BenchmarkParams

    def as_dict(self) -> dict:
        return asdict(self)


SHORT_RECORDING = "DVS128-2017-03-21-short.aedat"
LONG_RECORDING = "DVS128-2017-03-21T16-00-20-0700-0.aedat"

FULL = Params(
    quick=False,
    sudden_start=SuddenStartParams(
        speeds_m_s=tuple(round(0.2 + 0.2 * i, 2) for i in range(7)),  # 0.2 … 1.4 (section 5 maps finer grids)
        accels_m_s2=(2.0, 5.0),
        duration_s=3.0,
        sweep_lambdas_per_s=(4.0, 8.0, 12.0, 16.0, 20.0, 25.0, 30.0, 40.0, 60.0, 90.0),
    ),
    crossover=CrossoverParams(
        speeds_m_s=(0.1, 0.3, 0.5, 0.7, 0.9, 1.2, 1.5),
        accels_m_s2=(2.0, 5.0),
        tops=("two_tone", "textured"),
        frame_configs=FRAME_CONFIGS,
        seeds=(0, 1, 2, 3),
        duration_s=1.5,
        gains_per_s=(1.0, 2.0, 4.0, 8.0, 16.0, 30.0, 60.0, 90.0),
    ),
    figs45=Figs45Params(),
    fig8=Fig8Params(speed_m_s=0.3, duration_s=5.0),
    fig10=Fig10Params(duration_s=4.0),
    real_recording=RealRecordingParams(files=(SHORT_RECORDING, LONG_RECORDING)),
    benchmarks=BenchmarkParams(synthetic_seconds=4.0, reference_seconds=2.0, tonic_seconds=0.5),
)

QUICK = Params(
    quick=True,
    sudden_start=SuddenStartParams(
        speeds_m_s=(0.4, 1.0),
        accels_m_s2=(5.0,),
        duration_s=1.6,
        sweep_lambdas_per_s=(8.0, 20.0, 60.0),
        sweep_speed_m_s=0.4,
    ),
    crossover=CrossoverParams(
        speeds_m_s=(0.3, 0.9),
        accels_m_s2=(5.0,),
        tops=("two_tone", "textured"),
        frame_configs=(FRAME_CONFIGS[1], FRAME_CONFIGS[3]),
        seeds=(0, 1),
        duration_s=0.8,
        gains_per_s=(2.0, 30.0),
        sweep_duration_s=1.0,
    ),
    figs45=Figs45Params(),
    fig8=Fig8Params(speed_m_s=0.8, duration_s=3.2),
    fig10=Fig10Params(duration_s=2.4, frames=4),
    real_recording=RealRecordingParams(files=(SHORT_RECORDING,)),
    benchmarks=BenchmarkParams(
        synthetic_seconds=0.5,
        reference_seconds=0.25,
        tonic_seconds=0.05,
        rtf_duration_s=1.0,
        rss_duration_s=3.0,
        io_repeat=1,
    ),
)


def params_for(quick: bool) -> Params:
    return QUICK if quick else FULL


def with_stability_rule(p: Params, stability_rule: str) -> Params:
    """``p`` with its gain sweeps picking by ``stability_rule`` (one of :data:`evservo.runs.gains.STABILITY_RULES`)."""
    check_rule(stability_rule)
    return replace(
        p,
        sudden_start=replace(p.sudden_start, stability_rule=stability_rule),
        crossover=replace(p.crossover, stability_rule=stability_rule),
    )


def check_sweep_judgeable(rule: str, duration_s: float, onset_s: float | None, what: str) -> None:
    """Under the oscillation rule, a clear error when the sweep's runs (``duration_s``, the target starting
    at ``onset_s``) are too short for the rule's windows
    (:meth:`evservo.runs.stability.StabilityConfig.check_run`), said before any run starts; ``what``
    names the parameters to change."""
    if rule != "oscillation" or onset_s is None:
        return
    try:
        DEFAULT_STABILITY.check_run(duration_s, onset_s)
    except ValueError as exc:
        raise ValueError(f"{what}: {exc}; or pick with stability_rule 'reversals'") from None
