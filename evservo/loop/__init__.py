"""The closed loop: robot paths → world → DVS render → sensor → pipeline → stages → IBVS → q̇ → physics.

:class:`ClosedLoop` runs a :class:`Scenario` (the experiment) step by step under
:class:`LoopSettings` (the live tunables); each step returns a frozen :class:`Snapshot`.
Scenarios are built-in (:data:`BUILTIN`) or read from TOML (:func:`load_scenario`) and written back
(:func:`scenario_to_toml`).
"""

from .._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "BUILTIN": ".builtin_scenarios",
        "arm_still": ".builtin_scenarios",
        "builtin": ".builtin_scenarios",
        "circle": ".builtin_scenarios",
        "line": ".builtin_scenarios",
        "stop_and_go": ".builtin_scenarios",
        "sudden_start": ".builtin_scenarios",
        "sudden_start_textured": ".builtin_scenarios",
        "two_robots": ".builtin_scenarios",
        "DVS": ".closed_loop",
        "MAX_PHYSICS_DT_S": ".closed_loop",
        "RGB": ".closed_loop",
        "ClosedLoop": ".closed_loop",
        "DVS_HOME_VIEW_XY_M": ".scenario",
        "VIEW_LIMITS_XY_M": ".scenario",
        "Scenario": ".scenario",
        "load_scenario": ".scenario_toml",
        "load_toml": ".scenario_toml",
        "scenario_from_dict": ".scenario_toml",
        "scenario_from_text": ".scenario_toml",
        "scenario_to_toml": ".scenario_dump",
        "DEFAULT_PIPELINE": ".settings",
        "LoopSettings": ".settings",
        "TIMING_PARTS": ".snapshot",
        "Snapshot": ".snapshot",
    },
)
