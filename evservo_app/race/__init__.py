"""Race mode, in one place: two arms over the same robot path, the latency budget a frame camera pays,
and the presets that set both.

- :mod:`~evservo_app.race.loop` — :class:`~evservo_app.race.loop.RaceLoop`: two closed loops stepped in
  lockstep, their sides, error curves and verdict (:class:`~evservo_app.race.loop.RaceState`);
- :mod:`~evservo_app.race.budget` — :class:`~evservo_app.race.budget.LatencyBudget` and each loop's budget in ms;
- :mod:`~evservo_app.race.presets` — named conditions: scenario, source, race pair, budget, gains;
- :mod:`~evservo_app.race.plan` — :class:`~evservo_app.race.plan.LoopPlan` (budget and race of the next
  loop) and the loop factory that honours it;
- :mod:`~evservo_app.race.gui` — the Presets, Race and Latency budget folders and the two race columns
  (the only module here that imports viser).
"""
