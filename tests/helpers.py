"""Helpers shared by several test modules (pyproject.toml puts this folder on pytest's sys.path)."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym


def run_cli(*args: str, timeout: float = 300.0, **kwargs) -> subprocess.CompletedProcess:
    """``impedance-gym ARGS`` in a fresh interpreter; output captured, the exit code not checked."""
    return subprocess.run(
        [sys.executable, "-m", "impedance_gym.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
        **kwargs,
    )


class RandomPolicy:
    """Uniform random actions with SB3's ``predict`` signature."""

    def __init__(self, space: gym.spaces.Box, seed: int = 0) -> None:
        self.space = space
        self.space.seed(seed)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.space.sample(), None
