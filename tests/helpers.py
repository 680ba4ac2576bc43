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


def wilson(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval (no continuity correction) of the proportion ``successes / n``; NaNs when n = 0.

    scipy's ``binomtest(...).proportion_ci(method="wilson")``, for the gap scripts (``*_gap.py``).
    """
    if n == 0:
        return float("nan"), float("nan")
    from scipy.stats import binomtest  # here, not at the top: most users of this module never need scipy

    interval = binomtest(int(successes), int(n)).proportion_ci(confidence, method="wilson")
    return float(interval.low), float(interval.high)
