"""The fast renderer's per-frame kernels (numba, ``cache=True``):
:func:`evservo.world.raster.kernels.frame.render_frame` poses, culls, orders
(:mod:`evservo.world.raster.kernels.order`) and draws the primitives
(:mod:`evservo.world.raster.kernels.outline`, :mod:`evservo.world.raster.kernels.coverage`,
:mod:`evservo.world.raster.kernels.parts`) into the work arrays;
:mod:`evservo.world.raster.kernels.finish` writes the image. Camera frame as OpenCV, pixel
coordinates with pixel (k, r) the unit square centred on (k, r) (docs/conventions.md).
"""
