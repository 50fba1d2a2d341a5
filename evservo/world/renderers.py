"""The names of the image renderers a :class:`~evservo.world.sim.World` can use (no imports: cheap)."""

RENDERERS = ("pybullet",)
"""What can draw the cameras' images: ``"pybullet"`` (its TinyRenderer)."""
