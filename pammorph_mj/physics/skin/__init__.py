"""Skin design analytics (thesis chapter 3): FMC laminate theory, zero-Poisson honeycomb,
adhesive check and the in-plane stiffness budget, with the thesis's materials and skins as data
in ``skin/``.

Modules: :mod:`~pammorph_mj.physics.skin.laminate` (Eq. 18-27), :mod:`~pammorph_mj.physics.skin.honeycomb`
(Eq. 28-32), :mod:`~pammorph_mj.physics.skin.materials` (data loading) and
:mod:`~pammorph_mj.physics.skin.budget` (Fig. 50, 58, 74, §3.3.4).
"""

from pammorph_mj.physics.skin.budget import Budget, force_per_width, required_force_n
from pammorph_mj.physics.skin.honeycomb import HoneycombCell
from pammorph_mj.physics.skin.materials import (
    Laminate,
    Skin,
    load_honeycomb,
    load_laminate,
    load_materials,
    load_skin,
    load_skins,
)

__all__ = [
    "Budget",
    "HoneycombCell",
    "Laminate",
    "Skin",
    "force_per_width",
    "load_honeycomb",
    "load_laminate",
    "load_materials",
    "load_skin",
    "load_skins",
    "required_force_n",
]
