"""Table 4.1 (the section-4 λ sweep) puts each mode's run in the row of its own gain.

The frame camera's sweep runs only the grid gains its frame rate admits (30 fps: up to 60 /s), so its
list is shorter than the grid; the full report once indexed it by position and failed on the grid's
90 /s (IndexError), where a shorter list in the middle would have shifted its rows silently.
"""

from __future__ import annotations

from evservo.reproduce.common import DASH
from evservo.reproduce.params import FULL
from evservo.reproduce.sudden_start import classical_gains
from evservo.reproduce.sudden_start_report import sweep_rows


def _run(key: str, lam: float, reversals: int) -> dict:
    return {
        key: lam,
        "camera_reversals": reversals,
        "oscillation_px": 0.5,
        "stable": True,
        "lost": False,
        "max_error_px": 10.0 + lam,
    }


def test_each_modes_run_sits_in_its_own_gains_row_and_missing_gains_are_dashes():
    grid = [8.0, 20.0, 60.0, 90.0]
    classical = [_run("lambda_classical_per_s", lam, 1) for lam in (8.0, 60.0)]  # 20 and 90 not run
    events = [_run("lambda_per_s", lam, 2) for lam in grid]
    auto = [_run("lambda_per_s", lam, 3) for lam in reversed(grid)]  # order does not matter either
    rows = sweep_rows({"sweep_grid_per_s": grid, "sweep": {"classical": classical, "events": events, "auto": auto}})
    assert [r[0] for r in rows] == ["8", "20", "60", "90"]
    for row, lam in zip(rows, grid):
        c, e, a = row[1:6], row[6:11], row[11:16]
        assert c == ([DASH] * 5 if lam in (20.0, 90.0) else ["1", "0.50", "yes", "no", f"{10.0 + lam:.1f}"])
        assert e[0] == "2" and e[4] == f"{10.0 + lam:.1f}"
        assert a[0] == "3" and a[4] == f"{10.0 + lam:.1f}"


def test_the_full_reports_frame_camera_sweep_is_shorter_than_its_grid():
    """The case that failed: the full report's grid reaches past the 30 fps camera's bound."""
    p = FULL.sudden_start
    assert len(classical_gains(p)) < len(p.sweep_lambdas_per_s)
