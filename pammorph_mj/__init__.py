"""pammorph_mj: a MuJoCo multiphysics model of a PAM-driven span-morphing wing cell."""

__version__ = "0.1.0"

# the native MuJoCo plugins (pammorph.pam, pammorph.spring); a missing or stale build does not
# break the import: pammorph_mj.core.plugins.register() raises its reason where a plugin is needed
from pammorph_mj.core import plugins as _plugins  # noqa: E402

_plugins.register_quietly()
