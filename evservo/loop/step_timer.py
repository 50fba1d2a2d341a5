"""Where a step's wall time goes: :class:`StepTimer` splits it into :data:`TIMING_PARTS`.

The loop's stages run inside ``with timer.part(name):`` blocks; a part timed inside another (the frame
camera's renders inside its feature extraction) counts for itself only, not for the outer part too.
Wall times are the one thing in a step that is not deterministic; nothing in the loop reads them.

The timer is its own context manager (``part`` pushes the name, ``__enter__`` the start time): a dozen
parts a step cost a few microseconds, where a generator-based ``contextlib.contextmanager`` cost about
3 µs each.
"""

from __future__ import annotations

from time import perf_counter

from .snapshot import TIMING_PARTS


class StepTimer:
    """Wall seconds per part of one step (``seconds``, keys :data:`TIMING_PARTS`)."""

    __slots__ = ("seconds", "_names", "_starts", "_nested")

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(TIMING_PARTS, 0.0)
        self._names: list[str] = []
        self._starts: list[float] = []
        self._nested: list[float] = []

    def part(self, name: str) -> StepTimer:
        """Time the ``with`` block as part ``name``, less the parts timed inside it."""
        self._names.append(name)
        return self

    def __enter__(self) -> None:
        self._nested.append(0.0)
        self._starts.append(perf_counter())

    def __exit__(self, *exc) -> bool:
        spent = perf_counter() - self._starts.pop()
        self.seconds[self._names.pop()] += spent - self._nested.pop()
        if self._nested:
            self._nested[-1] += spent
        return False
