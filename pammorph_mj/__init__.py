"""pammorph_mj: a MuJoCo multiphysics model of a PAM-driven span-morphing wing cell."""

__version__ = "0.1.0"
