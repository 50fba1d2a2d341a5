"""Scene preparation of the fast renderer, done once per scene (plain numpy and pybullet queries):
pybullet's visual shapes read by rigid group (:mod:`.bodies`), made convex polyhedra
(:mod:`.shapes`), tiling boxes merged (:mod:`.merge`), nested shapes carved (:mod:`.carve`),
multi-coloured faces reduced to their seams (:mod:`.edges`) and everything packed into the
arrays the per-frame kernels read (:mod:`.pack`; their layout: :mod:`evservo.world.raster.layout`).
All coordinates in group frames, metres.
"""
