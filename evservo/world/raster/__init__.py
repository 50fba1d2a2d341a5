"""The fast renderer of the hand cameras: the scene's own primitives, exact area coverage.

:class:`FastRenderer` draws what a pinhole camera (:class:`~evservo.world.cameras.CameraSpec`, pose
``T_world_camera`` with OpenCV axes) sees of every visual primitive in a pybullet client, under the
flat lighting :func:`evservo.world.cameras.render` uses (each surface exactly its material colour),
so that it stands in for the TinyRenderer (kept as the reference, ``renderer="pybullet"``).

- Geometry: boxes exactly, cylinders, spheres and capsules as convex polyhedra within
  ``facet_tolerance_m`` of the true surface (:mod:`~evservo.world.raster.scene.shapes`), posed per
  render by pybullet's own link states (:mod:`~evservo.world.raster.scene.bodies`); boxes that tile
  a box merge into one (:mod:`~evservo.world.raster.scene.merge`), shapes nested in another are
  carved down to what sticks out (:mod:`~evservo.world.raster.scene.carve`).
- Order: primitives front to back by separating planes (:mod:`~evservo.world.raster.kernels.order`);
  one inside the outline of another drawn in front of it is skipped, and one of one colour whose
  outline covers the image ends the frame (:mod:`~evservo.world.raster.kernels.frame`).
- Pixels: each pixel is the mean of the scene over its unit square (exact polygon coverage), so
  that sub-pixel motion changes pixel values smoothly, as on a real sensor; composited front to
  back with saturation (:mod:`~evservo.world.raster.kernels.coverage` states the one approximation;
  faces of several colours by their seams, :mod:`~evservo.world.raster.kernels.parts`,
  :mod:`~evservo.world.raster.scene.edges`).
- Output: :meth:`FastRenderer.render_rgb` 8-bit like the TinyRenderer (it truncates), and
  :meth:`FastRenderer.render_float` linear float64, RGB or Rec. 601 grey, not quantised.
- Bodies added or removed since the last render are picked up at the next one; a body whose
  visual shapes change in place (``changeVisualShape``, or a new body reusing a removed body's
  id) needs :meth:`FastRenderer.refresh`.
- No far plane (everything beyond ``near_m`` is drawn); the TinyRenderer's is 5 m away, beyond
  the 4 m surround.

The package, top down::

    renderer.py     FastRenderer, RasterConfig: the entry point (re-exported here)
    scene/          once per scene (plain numpy, pybullet): read the bodies, build, merge, carve, pack
      bodies.py       SceneDescription: every body's visual primitives by rigid group; their poses now
      shapes.py       pybullet visual shapes as convex polyhedra (facet tolerance)
      merge.py        Primitive; boxes that tile a larger box merged into one
      carve.py        a shape nested in another cut down to the pieces sticking out
      edges.py        a multi-coloured face's seams as weighted segments
      pack.py         the primitives as the flat SceneArrays the kernels read; separating planes
    layout.py       what the kernels take: the named tuples (SceneArrays, Paint, Intrinsics, WorkBuffers)
                    and the names of their columns (PRIM_GROUP …) and codes (SEP_PLANE …)
    kernels/        once per frame (numba, cache=True)
      frame.py        render_frame: pose, cull, order, draw (the one kernel Python calls, with finish)
      order.py        front-to-back order by separating planes or rays
      outline.py      a one-coloured primitive's outline; hidden-by-outline tests
      coverage.py     exact area coverage of a polygon, composited front to back with saturation
      parts.py        faces of several coloured parts in one pass; the saturation test of a region
      finish.py       background, output type, work arrays ready for the next frame
"""

from ..renderers import RENDERERS, check_renderer
from .renderer import REC601_LUMA, TINY_RENDERER_BACKGROUND_RGB, FastRenderer, RasterConfig

__all__ = ["RENDERERS", "REC601_LUMA", "TINY_RENDERER_BACKGROUND_RGB", "RasterConfig", "FastRenderer", "check_renderer"]
