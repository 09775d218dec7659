"""Simulations: coupled runs of the models, the batch driver, the dm_env environment and the
scipy reference ODE. Built on :mod:`models`, :mod:`physics` and :mod:`control`.
"""
