"""Soak test: the app with several browser tabs for a long time; memory, speed and freshness sampled.

    .venv/bin/python scripts/soak.py [--duration 1800] [--tabs 3] [--sample-s 30] [--out soak/]
    make soak                       (30 minutes; SOAK_S=60 make soak for a minute)

Starts ``evservo app --port 0`` in its own process (its log in ``OUT/server.log``), opens ``--tabs``
tabs of Debian's chromium on it (playwright), lets the scenario repeat, and every ``--sample-s``
seconds writes one row of ``OUT/soak.csv``: seconds since start, the server's resident memory
(MiB), its CPU use (%), the real-time factor the status line shows, and each tab's freshness —
seconds since its status line last changed. At the end ``OUT/soak.png`` plots them.

It fails (exit code 1, the reasons printed) on any of: an exception in the server log (a
``Traceback`` or an ``ERROR`` line), a stale tab (not updated for :data:`STALE_S`), or the server's
memory growing by more than :data:`MAX_RSS_GROWTH` from its first sample after ``--warmup-s``.
"""

from __future__ import annotations

import argparse
import csv
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

STALE_S = 15.0
"""A tab is stale when its status line is older than this (s) *and* has not changed since the previous
sample. While the simulation plays, its ``t = … s`` changes at every GUI refresh (4–25 Hz measured here
with software WebGL) and the tab polls it once a second; on a loaded machine a page can be starved for
seconds (its age then jumps while its text still moves between samples: slow, not stale)."""
MAX_RSS_GROWTH = 0.10
"""Largest allowed growth of the server's resident memory over its post-warm-up baseline (fraction)."""
WATCH_JS = """() => {
  // Poll the status line once a second; note when its text last changed (it shows t = … s while playing).
  const statusText = () => {
    const hit = document.evaluate("//text()[contains(., 'Real-time factor')]", document, null,
                                  XPathResult.FIRST_ORDERED_NODE_TYPE, null).singleNodeValue;
    return hit ? hit.parentElement.textContent : null;
  };
  window.__soakLast = Date.now();
  window.__soakText = statusText();
  if (!window.__soakTimer) {
    window.__soakTimer = setInterval(() => {
      const text = statusText();
      if (text !== null && text !== window.__soakText) { window.__soakText = text; window.__soakLast = Date.now(); }
    }, 1000);
  }
  return window.__soakText !== null;
}"""
SAMPLE_JS = """() => {
  const m = (window.__soakText || "").match(/Real-time factor: ([0-9.]+)×/);
  return [(Date.now() - (window.__soakLast || 0)) / 1000, m ? parseFloat(m[1]) : null, window.__soakText];
}"""


def start_server(out: Path, scenario: str | None) -> tuple[subprocess.Popen, str]:
    code = "import sys; from evservo_app.cli import main; sys.exit(main())"
    argv = [sys.executable, "-c", code, "app", "--port", "0", "--data-dir", "off"]
    argv += ["--scenario", scenario] if scenario else []
    log = open(out / "server.log", "w")  # noqa: SIM115 (open for the server's lifetime)
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=log, text=True)
    for line in proc.stdout:
        if line.startswith("evservo app running at "):
            return proc, line.split("running at ")[1].split()[0]
    raise RuntimeError(f"the app did not start; see {out / 'server.log'}")


def log_problems(out: Path) -> list[str]:
    lines = (out / "server.log").read_text(errors="replace").splitlines()
    return [line for line in lines if "Traceback" in line or re.search(r"\bERROR\b", line)]


def plot(rows: list[dict], tabs: int, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = [r["t_s"] / 60 for r in rows]
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    axes[0].plot(t, [r["rss_mib"] for r in rows], "o-")
    axes[0].set_ylabel("server RSS (MiB)")
    axes[1].plot(t, [r["rtf"] if r["rtf"] is not None else float("nan") for r in rows], "o-")
    axes[1].set_ylabel("real-time factor")
    for k in range(tabs):
        axes[2].plot(t, [r[f"tab{k + 1}_fresh_s"] for r in rows], "o-", label=f"tab {k + 1}")
    axes[2].axhline(STALE_S, color="r", ls="--", label="stale")
    axes[2].set_ylabel("since last update (s)")
    axes[2].set_xlabel("minutes")
    axes[2].legend()
    fig.suptitle(f"evservo app soak: {tabs} tabs")
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def soak(duration_s: float, tabs: int, sample_s: float, warmup_s: float, out: Path, scenario: str | None) -> list:
    import psutil
    from browser_util import CHROMIUM_ARGS, chromium_or_skip
    from playwright.sync_api import sync_playwright

    out.mkdir(parents=True, exist_ok=True)
    proc, url = start_server(out, scenario)
    server = psutil.Process(proc.pid)
    rows = []
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=str(chromium_or_skip()), args=CHROMIUM_ARGS)
            pages = [browser.new_page(viewport={"width": 1400, "height": 900}) for _ in range(tabs)]
            for page in pages:
                page.goto(url)
                page.get_by_text("Real-time factor").first.wait_for(timeout=120_000)
                assert page.evaluate(WATCH_JS), "no status line in the page"
            start = time.monotonic()
            server.cpu_percent()
            texts = [None] * tabs
            while time.monotonic() - start < duration_s:
                time.sleep(min(sample_s, max(0.0, duration_s - (time.monotonic() - start))))
                samples = [page.evaluate(SAMPLE_JS) for page in pages]
                row = {"t_s": round(time.monotonic() - start, 1), "rss_mib": round(server.memory_info().rss / 2**20, 1),
                       "cpu_pct": server.cpu_percent(), "rtf": samples[0][1]}  # fmt: skip
                row.update({f"tab{k + 1}_fresh_s": round(s[0], 2) for k, s in enumerate(samples)})
                row["stale_tabs"] = sum(s[0] > STALE_S and s[2] == last for s, last in zip(samples, texts))
                texts = [s[2] for s in samples]
                row["log_problems"] = len(log_problems(out))
                rows.append(row)
                print(", ".join(f"{k} {v}" for k, v in row.items()), flush=True)
            browser.close()
    finally:
        proc.terminate()
        proc.wait(60)
    with open(out / "soak.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["t_s"])
        writer.writeheader()
        writer.writerows(rows)
    if rows:
        plot(rows, tabs, out / "soak.png")
    return judge(rows, tabs, warmup_s, log_problems(out))


def judge(rows: list[dict], tabs: int, warmup_s: float, log_lines: list[str]) -> list[str]:
    """The soak's verdict: one line per problem (none: passed)."""
    problems = [f"server log: {line}" for line in log_lines]
    for r in rows:
        if r["stale_tabs"]:
            ages = [r[f"tab{k + 1}_fresh_s"] for k in range(tabs)]
            problems.append(
                f"{r['stale_tabs']} tab(s) stale at {r['t_s']} s: unchanged since the last sample, ages {ages} s"
            )
    after = [r for r in rows if r["t_s"] >= warmup_s]
    if len(after) >= 2:
        base, peak = after[0]["rss_mib"], max(r["rss_mib"] for r in after[1:])
        growth = (peak - base) / base
        print(f"server RSS {base:.0f} MiB after warm-up, peak {peak:.0f} MiB later: {100 * growth:+.1f} %")
        if growth > MAX_RSS_GROWTH:
            problems.append(f"server RSS grew {100 * growth:.1f} % (> {100 * MAX_RSS_GROWTH:.0f} %)")
    elif rows:
        problems.append(f"no two samples after the {warmup_s:g} s warm-up: run longer or sample more often")
    return problems


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=1800.0, help="seconds of soak (default 1800)")
    ap.add_argument("--tabs", type=int, default=3, help="browser tabs (default 3)")
    ap.add_argument("--sample-s", type=float, default=30.0, help="seconds between samples (default 30)")
    ap.add_argument("--warmup-s", type=float, default=60.0, help="RSS baseline: the first sample after this (s)")
    ap.add_argument("--out", type=Path, default=ROOT / "soak", help="folder for soak.csv, soak.png, server.log")
    ap.add_argument("--scenario", help="the app's scenario (default its first)")
    args = ap.parse_args(argv)
    if not (args.duration > 0 and args.tabs >= 1 and args.sample_s > 0 and args.warmup_s >= 0):
        ap.error("--duration, --sample-s must be > 0, --tabs >= 1, --warmup-s >= 0")
    problems = soak(args.duration, args.tabs, args.sample_s, args.warmup_s, args.out, args.scenario)
    for p in problems:
        print("SOAK FAILED:", p)
    print("soak passed" if not problems else f"soak failed ({len(problems)} problems)", f"- {args.out}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
