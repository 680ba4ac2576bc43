"""impedance_gym: Gymnasium environments for learning-based impedance control.

Importing the package registers its environments with Gymnasium.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("impedance_gym")
except PackageNotFoundError:  # pragma: no cover - source tree without install
    __version__ = "0.0.0"

from .envs import register_envs

register_envs()

__all__ = ["__version__", "register_envs"]
