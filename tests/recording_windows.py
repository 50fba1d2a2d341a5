"""Which windows of the real DVS128 recording the pen moves in, judged from the raw events alone (no
pipeline): the independent reference of the replay and tracker tests."""

from __future__ import annotations

import numpy as np

WINDOW_US = 100_000
"""The windows are 100 ms long."""


def judge_windows(events: np.ndarray, window_us: int = WINDOW_US, lifetime_windows: int = 2):
    """Judge the 100 ms windows from the raw event rate alone (no pipeline).

    Background level: the median raw event count per window over the recording (37 events per
    100 ms here, about 0.02 Hz per pixel; the bar is in view in less than half the windows).
    *Moving*: the window holds at least 50× that. *Quiet*: the window and the ``lifetime_windows``
    before it hold at most 3× that (a cluster lives up to 150 ms after its last member, so the
    activity of a busy window can keep a cluster alive into the next two). Windows that are
    neither (entry and exit of the sweeps, the top-edge activity) are not judged.
    On the short recording: moving 19–25 and 37–44; quiet 3–17, 30–36, 48–55.
    """
    counts = np.bincount((events["t"] - events["t"][0]) // window_us)
    background = np.median(counts)
    low = counts <= 3 * background
    quiet = low.copy()
    for lag in range(1, lifetime_windows + 1):
        quiet[lag:] &= low[:-lag]
        quiet[:lag] = False
    return np.flatnonzero(counts >= 50 * background), np.flatnonzero(quiet)
