"""The names of the image renderers a :class:`~evservo.world.sim.World` can use (no imports: cheap)."""

RENDERERS = ("fast", "pybullet")
"""What can draw the cameras' images: ``"fast"`` (the scene's primitives with exact area coverage,
:mod:`evservo.world.raster`; the default) or ``"pybullet"`` (its TinyRenderer, kept as the reference)."""


def check_renderer(name, parameter: str = "renderer") -> str:
    """``name`` if it is one of :data:`RENDERERS`, else a ValueError naming ``parameter``, the value and the choices."""
    if not isinstance(name, str) or name not in RENDERERS:
        raise ValueError(f"{parameter} must be one of {RENDERERS}, got {name!r}")
    return name
