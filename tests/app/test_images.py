"""The panels' images come from a plain View with no GUI (evservo_app.logic.images): each render
function draws an empty view (nothing captured yet) and a view with events and four points."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from evservo.events import EVENT_DTYPE
from evservo_app.logic import images
from evservo_app.logic.view import view_of


def _view(**snapshot):
    return view_of(SimpleNamespace(sim_time_s=0.5, **snapshot), ())


def test_an_empty_view_draws_every_panel_saying_what_is_missing():
    view = _view()
    assert images.render_events(view).shape == (128 * images.EVENT_SCALE, 128 * images.EVENT_SCALE, 3)
    assert images.render_clusters(view).shape == (128 * images.EVENT_SCALE, 128 * images.EVENT_SCALE, 3)
    assert images.render_rgb(view).shape == (images.RGB_WIDTH * 3 // 4, images.RGB_WIDTH, 3)


def test_events_and_four_points_are_drawn():
    events = np.zeros(3, dtype=EVENT_DTYPE)
    events["x"], events["y"], events["p"], events["t"] = (10, 60, 100), (20, 64, 100), (1, 0, 1), (1, 2, 3)
    pts = np.array([[50.0, 64.0], [78.0, 64.0], [64.0, 50.0], [64.0, 78.0]])
    empty = images.render_events(_view())
    drawn = images.render_events(
        _view(
            pipeline_result=SimpleNamespace(
                events=events, filtered=events, transitions=None, classes=[], t_us=3, avf=SimpleNamespace(points_px=pts)
            ),
        )
    )
    assert drawn.shape == empty.shape and np.count_nonzero(np.any(drawn != empty, axis=2)) > 500
    frame = np.full((96, 128, 3), 90, np.uint8)
    rgb = images.render_rgb(_view(rgb=frame, rgb_time_s=0.4))
    assert rgb.shape == (images.RGB_WIDTH * 3 // 4, images.RGB_WIDTH, 3)
