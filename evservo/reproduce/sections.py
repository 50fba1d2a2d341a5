"""The report's sections, in its order (``evservo reproduce --only`` takes a comma-separated subset)."""

SECTION_NAMES = ("figs45", "fig8", "fig10", "sudden_start", "crossover", "real_recording", "benchmarks")
