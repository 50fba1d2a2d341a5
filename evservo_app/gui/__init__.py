"""The app's viser layer: GUI handles built from and refreshed with :mod:`evservo_app.logic`'s plain
values. Callbacks only write settings or queue commands for the sim thread; no numerics here.
"""
