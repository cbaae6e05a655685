"""sb3_core: CORE and its baselines for Stable-Baselines3."""

from sb3_core.version import __version__

__all__ = ["__version__"]
