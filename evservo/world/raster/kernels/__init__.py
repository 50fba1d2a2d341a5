"""The fast renderer's per-frame kernels (numba, ``cache=True``): :func:`.frame.render_frame` poses,
culls, orders (:mod:`.order`) and draws the primitives (:mod:`.outline`, :mod:`.coverage`,
:mod:`.parts`) into the work arrays; :mod:`.finish` writes the image. Camera frame as OpenCV,
pixel coordinates with pixel (k, r) the unit square centred on (k, r) (docs/conventions.md).
"""
