"""The package list, found rather than written by hand (everything else is in pyproject.toml).

The repository root is the package ``impedance_gym`` (``package-dir`` in pyproject.toml), and
``[tool.setuptools.packages.find]`` cannot put a prefix before the names it finds; so the
subpackages are found here, as every folder with an ``__init__.py``, and named
``impedance_gym.<folder>``. ``tests/`` and ``docs/`` have no ``__init__.py`` and are not shipped
(tests/test_packaging.py checks that every folder of modules is a package, so none is missed).
"""

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py

SUBPACKAGES = find_packages(where=".", exclude=["tests", "tests.*", "build", "build.*"])


class BuildPy(build_py):
    """setuptools' build_py, without this file: it sits in the package's folder, but is no module of it
    (distutils would skip it only when run as ``python setup.py``, not from a PEP 517 build)."""

    def find_package_modules(self, package: str, package_dir: str) -> list[tuple[str, str, str]]:
        found = super().find_package_modules(package, package_dir)
        return [entry for entry in found if (entry[0], entry[1]) != ("impedance_gym", "setup")]


setup(
    packages=["impedance_gym", *(f"impedance_gym.{name}" for name in SUBPACKAGES)],
    cmdclass={"build_py": BuildPy},
)
