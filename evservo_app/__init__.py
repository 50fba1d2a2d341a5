"""The evservo browser app: a thin viser layer over the headless core (:mod:`evservo`).

Start it with ``make demo`` or ``evservo app [--host 127.0.0.1] [--port 8080] [--scenario NAME]``
and open the printed URL (it binds 127.0.0.1 unless told otherwise; the Docker image passes
``--host 0.0.0.0``). Three subpackages, imported one way (logic ← race ← gui; a test says so), and the
entry points on top. Modules, one job each (``tests/app/test_layout.py`` checks that this map names
every module):

Entry points
    - :mod:`evservo_app.main` — the :class:`~evservo_app.main.App`: viser server, GUI thread; ``default_app``;
    - :mod:`evservo_app.launch` — ``evservo app``: port and address checks, the data folder, serving;
    - :mod:`evservo_app.cli` — the installed ``evservo`` command: the core's CLI plus ``app`` and ``clip``;
    - :mod:`evservo_app.measure` — GUI rate and real-time factor, headless vs. with browser tabs;
    - :mod:`evservo_app.clip_run` — a headless run's clip (``evservo clip``), for the report;
    - :mod:`evservo_app.publish_probe` — the ``publishing`` benchmark probe (sim thread + panel images).

:mod:`evservo_app.logic` — plain logic; never imports viser
    - :mod:`evservo_app.logic.scenarios` — the built-in scenarios and the settings each starts with;
    - :mod:`evservo_app.logic.runner` — the sim thread: steps the loop at real time, applies settings, runs commands;
    - :mod:`evservo_app.logic.rates` — real-time factor and step rate over a sliding window;
    - :mod:`evservo_app.logic.settings_map` — GUI value ↔ :class:`evservo.loop.LoopSettings`: every slider;
    - :mod:`evservo_app.logic.view` — one snapshot (+ the display window of packets) → a plain ``View``;
    - :mod:`evservo_app.logic.images` — a ``View`` → the panels' images (event camera, clusters, frame camera);
    - :mod:`evservo_app.logic.drawing`, :mod:`evservo_app.logic.plots` — image primitives; uPlot chart data;
    - :mod:`evservo_app.logic.status` — the status line;
    - :mod:`evservo_app.logic.text` — text from outside (file names, errors) made safe for viser's markdown;
    - :mod:`evservo_app.logic.notify` — errors → a notification in the tab that caused them and the log;
    - :mod:`evservo_app.logic.data_folder` — what server files replay may read;
    - :mod:`evservo_app.logic.replay_source` — a recording replayed through the pipeline as a loop (and its seek);
    - :mod:`evservo_app.logic.timeline` — the last 10 s of published steps, the time cursor every panel shares;
    - :mod:`evservo_app.logic.markers` — the timeline's markers (onset, first command, stage switch), strip, legend;
    - :mod:`evservo_app.logic.clip` — the timeline's steps as clip frames (panels, time, markers) and their MP4;
    - :mod:`evservo_app.logic.settings_file` — the settings as a scenario TOML, and such a file read back.
    - :mod:`evservo_app.logic.live_source` — a live camera or DV stream (read in a child) as a loop; its status;
    - :mod:`evservo_app.logic.events_only_snapshot` — the fields the replay's and the live camera's snapshots share.

:mod:`evservo_app.race` — race mode, in one place
    - :mod:`evservo_app.race.loop` — two closed loops in lockstep, their error curves and the verdict;
    - :mod:`evservo_app.race.budget` — the latency budget: the frame camera's pipeline and the DVS rate, in ms;
    - :mod:`evservo_app.race.presets` — named conditions: scenario, source, race pair, budget and gains;
    - :mod:`evservo_app.race.plan` — what the next loop is built with (budget, race) and the loop factory;
    - :mod:`evservo_app.race.gui` — the Presets, Race and Latency budget folders and the race's columns.

:mod:`evservo_app.gui` — the viser layer
    - :mod:`evservo_app.gui.controls` — controls → new settings / commands (no numerics in callbacks);
    - :mod:`evservo_app.gui.band_controls` — the band [τ1, τ2]: range slider, τ1/τ2 fields (ms), 'Band follows τ_b';
    - :mod:`evservo_app.gui.writes` — the one way the app writes a control: never an echo of its own value;
    - :mod:`evservo_app.gui.panels` — the image and chart panels;
    - :mod:`evservo_app.gui.scene` — the 3D scene (PA10, table, mobile robots, camera frustums, paths);
    - :mod:`evservo_app.gui.replay_controls` — the Replay folder: upload or server path → a replay;
    - :mod:`evservo_app.gui.timeline_controls` — the Timeline folder: cursor, ±1/10 ms, markers, Live; seek, speed;
    - :mod:`evservo_app.gui.clip_controls` — *Save clip*: the MP4 download, the 3D view from the tab's render;
    - :mod:`evservo_app.gui.settings_file` — Settings file: export (a download), load (upload or a server file);
    - :mod:`evservo_app.gui.live_controls` — the Live camera folder: connect, record a clip (download), disconnect;
    - :mod:`evservo_app.gui.upload_guard` — refuses an upload over the limit before it is transferred;
    - :mod:`evservo_app.gui.number_hint` — a word when text typed into a number box vanishes;
    - :mod:`evservo_app.gui.steady_text` — text blocks that keep their height, so the controls below never move.
"""
