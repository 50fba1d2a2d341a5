"""The app's plain logic: no viser here, nor in anything it imports (``tests/app/test_layout.py``).

Settings ↔ GUI values, the sim thread, snapshots → views → images and chart data, the status line,
error reports, the data folder and replayed recordings: each a function or a small class over plain
values, testable without a server or a browser.
"""
