"""The evservo browser app: a thin viser layer over the headless core (:mod:`evservo`).

Start it with ``make demo`` or ``evservo app [--host 127.0.0.1] [--port 8080] [--scenario NAME]``
and open the printed URL (it binds 127.0.0.1 unless told otherwise; the Docker image passes
``--host 0.0.0.0``). Modules, one job each:

- :mod:`evservo_app.main` — the :class:`~evservo_app.main.App`: viser server, GUI thread;
- :mod:`evservo_app.launch` — ``evservo app``: port and address checks, the data folder, serving;
- :mod:`evservo_app.notify` — errors → a notification in the tab that caused them and the log;
- :mod:`evservo_app.data_folder`, :mod:`evservo_app.upload_guard` — what server files and uploads may reach;
- :mod:`evservo_app.runner` — the sim thread: steps the loop at real time, applies settings, runs commands;
- :mod:`evservo_app.controls` — controls → new settings / commands (no numerics in callbacks);
- :mod:`evservo_app.settings_map` — pure GUI value ↔ :class:`evservo.loop.LoopSettings` mapping;
- :mod:`evservo_app.view` — one snapshot (+ the display window of packets) → a plain ``View``;
- :mod:`evservo_app.panels`, :mod:`evservo_app.drawing`, :mod:`evservo_app.plots` — the images and uPlot charts;
- :mod:`evservo_app.scene` — the 3D scene (PA10, table, mobile robots, camera frustums, paths);
- :mod:`evservo_app.status` — the status line; :mod:`evservo_app.core` — scenarios and the loop factory;
- :mod:`evservo_app.measure` — GUI rate and real-time factor, headless vs. with browser tabs.
"""
