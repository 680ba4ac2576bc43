"""What produced a run: the git commit of the source, the package versions, the machine."""

from __future__ import annotations

import datetime
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

PACKAGES: tuple[str, ...] = (
    "impedance_gym",
    "stable_baselines3",
    "torch",
    "gymnasium",
    "numpy",
    "mujoco",
    "robosuite",
    "pin",
    "sb3_contrib",
    "rl_zoo3",
    "ray",
)
"""Distributions whose versions are recorded (missing ones are recorded as None)."""


def package_versions(names: tuple[str, ...] = PACKAGES) -> dict[str, str | None]:
    """Installed version of each distribution, None if it is not installed."""
    versions: dict[str, str | None] = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def _git(source: Path, *args: str) -> str | None:
    try:
        result = subprocess.run(
            ["git", "-C", str(source), *args], capture_output=True, text=True, timeout=10, check=False
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return result.stdout.strip() if result.returncode == 0 else None


def git_state(source: Path | None = None) -> dict[str, Any]:
    """``{"commit": sha or None, "dirty": bool or None}`` of the repository holding ``source``.

    ``source`` defaults to the impedance_gym package folder; ``dirty`` means
    tracked files differ from the commit. Both are None outside a git checkout
    (an installed wheel).
    """
    if source is None:
        source = Path(__file__).resolve().parent.parent  # the package root
    commit = _git(source, "rev-parse", "HEAD")
    if commit is None:
        return {"commit": None, "dirty": None}
    status = _git(source, "status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def provenance(command: str) -> dict[str, Any]:
    """One invocation's record: command, time (UTC), git state, python, platform, package versions."""
    return {
        "command": command,
        "started_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "git": git_state(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "packages": package_versions(),
    }
