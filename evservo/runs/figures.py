"""What every PNG of the project shares: the atomic saver and the stage shading (matplotlib, Agg).

Stage names come from :data:`evservo.control.stages.STAGE_NAMES`; the colours live here.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..control.stages import STAGE_NAMES  # noqa: E402
from ..io.atomic import atomic_write  # noqa: E402

STAGE_COLOURS = {1: "#e4e4e4", 2: "#c6e2ff", 3: "#ffe0b3"}
"""Background colour of each stage's span on a time axis."""


def stage_label(stage: int) -> str:
    """``"stage 2 AVF servo"``: the legend label of a stage."""
    return f"stage {stage} {STAGE_NAMES.get(stage, '?')}"


def save_figure(fig, path: Path | str, dpi: int = 110) -> Path:
    """Write ``fig`` as a PNG at ``path`` atomically (a reader never sees half a file) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)
    return path


def shade_stages(ax, t: np.ndarray, stage: np.ndarray, label: bool = True) -> None:
    """Colour the spans of constant stage along ``t`` (s); a span runs from its first sample to the
    next span's first sample (the last one to the last sample), so the spans tile the axis."""
    t, stage = np.asarray(t), np.asarray(stage)
    if t.size == 0:
        return
    seen: set[int] = set()
    start = 0
    for i in range(1, t.size + 1):
        if i == t.size or stage[i] != stage[start]:
            st = int(stage[start])
            ax.axvspan(
                t[start],
                t[min(i, t.size - 1)],
                color=STAGE_COLOURS.get(st, "#ffffff"),
                lw=0,
                zorder=0,
                label=stage_label(st) if label and st not in seen else None,
            )
            seen.add(st)
            start = i
