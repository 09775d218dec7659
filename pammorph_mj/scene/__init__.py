"""Scene descriptions (poses, meshes, polylines) and the meshes they are built from.

Data only: no viewer. :mod:`pammorph_mj.output.recording` turns them into rerun entities.
"""
