"""Scene preparation of the fast renderer, done once per scene (plain numpy and pybullet queries):
pybullet's visual shapes read by rigid group (:mod:`evservo.world.raster.scene.bodies`), made convex
polyhedra (:mod:`evservo.world.raster.scene.shapes`), tiling boxes merged
(:mod:`evservo.world.raster.scene.merge`), nested shapes carved (:mod:`evservo.world.raster.scene.carve`),
multi-coloured faces reduced to their seams (:mod:`evservo.world.raster.scene.edges`) and everything
packed into the arrays the per-frame kernels read (:mod:`evservo.world.raster.scene.pack`; their
layout: :mod:`evservo.world.raster.layout`). All coordinates in group frames, metres.
"""
