"""Checks of a command's outputs before it runs: a run's results are never lost to a bad ``--out``.

:func:`check_outputs` refuses an output directory that is a file or cannot be created or written,
and a recording (``--record``) of an unknown suffix, into a missing or read-only directory, or
onto a directory or the name of an unfinished temporary file. Each refusal is a ``ValueError``
naming the flag, the path and the fix.
"""

from __future__ import annotations

from pathlib import Path

from ..io.atomic import check_writable_dir, check_writable_file, is_partial_name


def check_outputs(out_dir: Path, record: Path | None = None) -> None:
    """Refuse now what would fail only after the run: ``--out DIR`` and ``--record FILE``."""
    check_writable_dir(out_dir, "--out")
    if record is None:
        return
    from ..io.open import WRITERS

    if record.suffix.lower() not in WRITERS:
        raise ValueError(f"--record {record}: unknown suffix {record.suffix!r}; use one of {sorted(WRITERS)}")
    if is_partial_name(record):
        raise ValueError(f"--record {record}: that name is reserved for unfinished temporary files; pick another")
    check_writable_file(record, "--record")
