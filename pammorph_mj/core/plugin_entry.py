"""mujoco's plugin entry point (``mujoco.plugins`` in pyproject.toml): ``import mujoco`` loads
the plugin library, so stock tools (``python -m mujoco.viewer --mjcf=...``) open the model files.

Its module imports nothing: when ``import pammorph_mj`` is what imports mujoco, the package's
plugin loader is half-initialised at that moment and registers the library itself right after.
"""

from __future__ import annotations

import sys


def register() -> None:
    """Registers the plugin library (a failure is kept for pammorph_mj's own explicit call)."""
    loader = sys.modules.get("pammorph_mj.core.plugins")
    if loader is not None and not hasattr(loader, "register_quietly"):
        return   # pammorph_mj.core.plugins is importing mujoco now; it registers once loaded
    from pammorph_mj.core import plugins  # deferred: see the module docstring
    plugins.register_quietly()
