"""Where a step's wall time goes: :class:`StepTimer` splits it into :data:`TIMING_PARTS`.

The loop's stages run inside ``with timer.part(name):`` blocks; a part timed inside another (the frame
camera's renders inside its feature extraction) counts for itself only, not for the outer part too.
Wall times are the one thing in a step that is not deterministic; nothing in the loop reads them.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

from .snapshot import TIMING_PARTS


class StepTimer:
    """Wall seconds per part of one step (``seconds``, keys :data:`TIMING_PARTS`)."""

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(TIMING_PARTS, 0.0)
        self._nested: list[float] = []

    @contextmanager
    def part(self, name: str) -> Iterator[None]:
        """Time the block as part ``name``, less the parts timed inside it."""
        start = time.perf_counter()
        self._nested.append(0.0)
        try:
            yield
        finally:
            spent = time.perf_counter() - start
            self.seconds[name] += spent - self._nested.pop()
            if self._nested:
                self._nested[-1] += spent
