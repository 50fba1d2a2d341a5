"""``evservo reproduce``: the paper's experiments and the benchmarks, in one command, into one report.

One module per experiment, each with a *plan* (:mod:`evservo.runs.plans`: batches of sweep-engine
runs, keyed by fingerprint and kept in the result store ``OUT/runs/``, or of tasks) and a ``finish``
that writes its figures and returns its results and markdown:

- :mod:`.figs45` — figures 4–5, two robots at known speeds, split by speed class;
- :mod:`.fig8` — figure 8, the Δt histogram at the three phases and its flatness measure;
- :mod:`.fig10` — figure 10, the arm still, the four AVF over time;
- :mod:`.sudden_start` (+ :mod:`.sudden_start_report`) — speeds × accelerations × modes, same gain
  and each mode's own highest stable gain, with and without the feed-forward;
- :mod:`.real_recording` — clusters and AVF on the real DVS128 recordings;
- :mod:`.benchmarks_report` — the benchmarks' section from what :mod:`evservo.bench` measured
  (:mod:`evservo.bench.peers`: pipeline against dv-processing and tonic, event files, the closed
  loop's real-time factor, peak RSS);
- :mod:`.report` — ``index.md`` and ``results.json``; :mod:`.params` — full and quick parameters;
  :mod:`.orchestrate` — the whole run; :mod:`evservo.cli.reproduce` — the command line.
"""
