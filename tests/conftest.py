"""Shared test fixtures: where the real DVS128 recordings are, and a skip when they are absent."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DVS128_DIR = ROOT.parent / "shared" / "data" / "dvs128"
SHORT_RECORDING = DVS128_DIR / "DVS128-2017-03-21-short.aedat"
LONG_RECORDING = DVS128_DIR / "DVS128-2017-03-21T16-00-20-0700-0.aedat"


@pytest.fixture
def short_recording() -> Path:
    """The 6.18 s real DVS128 recording; skips where ../shared/data/dvs128 is absent."""
    if not SHORT_RECORDING.is_file():
        pytest.skip(f"real DVS128 recording not found at {SHORT_RECORDING} (../shared/data/dvs128 is absent)")
    return SHORT_RECORDING


@pytest.fixture
def long_recording() -> Path:
    """The 23.5 s real DVS128 recording; skips where ../shared/data/dvs128 is absent."""
    if not LONG_RECORDING.is_file():
        pytest.skip(f"real DVS128 recording not found at {LONG_RECORDING} (../shared/data/dvs128 is absent)")
    return LONG_RECORDING


@pytest.fixture(scope="module")
def browser():
    """Debian's chromium, one per test module (see tests/browser_util.py; skips, or fails in CI, without it)."""
    from browser_util import launched_chromium

    with launched_chromium() as b:
        yield b
