"""Helpers for the app tests: a small fake loop (for failure paths), a free port, and
finding a browser for playwright."""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pytest

from evservo.events import EVENT_DTYPE
from evservo.pipeline.config import PipelineConfig
from evservo_app.measure import (
    CHROMIUM_ARGS as CHROMIUM_ARGS,
)  # the flags the app's own measurements launch chromium with

CHROMIUM = Path("/usr/bin/chromium")
ARTIFACTS = Path(__file__).resolve().parents[1] / "test-artifacts"


IMAGE_HASH_JS = """(img) => {
  if (!img.complete || img.naturalWidth === 0) return null;
  const c = document.createElement('canvas');
  c.width = img.naturalWidth; c.height = img.naturalHeight;
  const g = c.getContext('2d'); g.drawImage(img, 0, 0);
  const d = g.getImageData(0, 0, c.width, c.height).data;
  let h = 0;
  for (let i = 0; i < d.length; i += 1) h = (h * 31 + d[i]) % 2147483647;
  return h;
}"""
"""A hash of an <img>'s pixels as the page decoded them (null before it loads): the tests compare images by it."""


def wait_for(cond, timeout_s: float = 10.0, what: str = "condition", poll_s: float = 0.05):
    """Wait (bounded) for ``cond()`` to be truthy, which another thread or the page brings about; returns it.

    Fails the test naming ``what`` after ``timeout_s`` s. The bound is a ceiling for a loaded machine, never
    a measurement: each caller waits for a state, not for a time."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        value = cond()
        if value:
            return value
        time.sleep(poll_s)
    pytest.fail(f"timed out after {timeout_s} s waiting for {what}")


@contextlib.contextmanager
def launched_chromium():
    """Debian's chromium launched by playwright with the app's flags (skips, or fails in CI, without it)."""
    exe = chromium_or_skip()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(exe), args=CHROMIUM_ARGS)
        try:
            yield browser
        finally:
            browser.close()


@contextlib.contextmanager
def connected_page(browser, url: str, timeout_ms: float = 30_000, height_px: int = 1000, **page_options):
    """A 1600 × ``height_px`` tab on the app at ``url``, once connected (its status line has arrived)."""
    ARTIFACTS.mkdir(exist_ok=True)
    page = browser.new_page(viewport={"width": 1600, "height": height_px}, **page_options)
    try:
        page.goto(url)
        page.get_by_text("Real-time factor").first.wait_for(timeout=timeout_ms)
        yield page
    finally:
        page.close()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def chromium_or_skip() -> Path:
    """Debian's chromium; in CI (CI=true) its absence fails the test instead of skipping it."""
    path = CHROMIUM if CHROMIUM.is_file() else (Path(p) if (p := shutil.which("chromium")) else None)
    if path is None:
        reason = (
            "Debian chromium not installed at /usr/bin/chromium (run `make test` as root, or apt-get install chromium)"
        )
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"CI=true but {reason}")
        pytest.skip(reason)
    return path


def dismiss_webgl_notice(page) -> None:
    """Close viser's 'Software WebGL rendering detected' notice (SwiftShader here) before screenshots."""
    notice = page.locator(".mantine-Notification-root", has_text="Software WebGL")
    if notice.count():
        # the button's own click(), not a pointer click: on a loaded machine playwright's wait for a
        # still, unobscured target timed out while the notice slid in (cosmetic: for screenshots only)
        try:
            notice.first.locator("button").first.evaluate("button => button.click()", timeout=10_000)
        except Exception as exc:  # playwright's TimeoutError: the page was too busy to run it in time
            if "Timeout" not in type(exc).__name__:
                raise


@dataclass(frozen=True)
class FakeSettings:
    """Stands in for LoopSettings: the same field names the app maps its controls to."""

    pipeline: PipelineConfig = field(default_factory=PipelineConfig)
    lambda_per_s: float = 0.5
    mode: str = "auto"
    forced_stage: int | None = None
    robot_speed_scale: float = 1.0

    def __post_init__(self) -> None:
        if not 0 <= self.lambda_per_s <= 100:
            raise ValueError(f"LoopSettings.lambda_per_s must be in 0..100 1/s, got {self.lambda_per_s}")


@dataclass(frozen=True)
class FakeSnapshot:
    sim_time_s: float
    stage: int
    stage_reason: str
    mode: str
    events: np.ndarray
    s_d: object = None


class FakeLoop:
    """A loop whose events are a bright square sliding right; ``fail_at`` makes step k raise."""

    def __init__(
        self, settings: FakeSettings = FakeSettings(), dt_s: float = 0.005, fail_at: int | None = None
    ) -> None:
        self.settings = settings
        self.dt_s = dt_s
        self.fail_at = fail_at
        self.steps = 0
        self.applied: list[FakeSettings] = []
        self.reset()

    def reset(self):
        self.t = 0.0
        self.stage, self.reason, self.sd = 1, "start", None
        self.snapshot = FakeSnapshot(0.0, 1, "start", self.settings.mode, np.zeros(0, EVENT_DTYPE))
        return self.snapshot

    def apply(self, settings) -> None:
        self.settings = settings
        self.applied.append(settings)

    def force_stage(self, stage) -> None:
        if stage in (2, 3) and self.sd is None:
            raise ValueError("no s_d")
        self.stage, self.reason = (stage or self.stage), "forced by user" if stage else "released by user"

    def capture_sd(self) -> None:
        self.sd = np.zeros(8)

    def step(self):
        self.steps += 1
        if self.fail_at is not None and self.steps == self.fail_at:
            raise RuntimeError("fake failure in step")
        self.t += self.dt_s
        x0 = int(self.t * 40) % 100
        ev = np.zeros(64, EVENT_DTYPE)
        ev["t"] = int(self.t * 1e6)
        ev["x"] = x0 + np.arange(64) % 8
        ev["y"] = 60 + np.arange(64) // 8
        ev["p"] = np.arange(64) % 2
        self.snapshot = replace(
            self.snapshot,
            sim_time_s=self.t,
            stage=self.stage,
            stage_reason=self.reason,
            events=ev,
            s_d=self.sd,
            mode=self.settings.mode,
        )
        return self.snapshot
