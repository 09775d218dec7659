"""MuJoCo models: MJCF/MjSpec building, parameters and named accessors per apparatus.

The SPTA, the x-frame, the morphing cell and the skin sample. Built on :mod:`physics` and
:mod:`scene`; knows nothing of run loops or output.
"""
