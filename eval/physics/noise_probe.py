"""How much exploration noise a fragile task survives: white noise on a residual agent's zero action.

Before training a residual agent on a task whose part can break (PegInHole-v1, Wipe-v1), this measures
what a PPO policy at its initial noise does: it plays the all-zero residual action (the scripted
baseline at the env's fixed gains) plus Gaussian noise of standard deviation ``std`` in unit action
coordinates on the ``trajectory`` slice, the ``gains`` slices, or ``all``, and counts the episodes that
break the part and those that succeed::

    impedance-gym noise-probe --env impedance_gym/PegInHole-v1 --gains variable_kd \
        --env-kwargs 'fixed_gains={K: [500, 500, 2500, 50, 50, 50], damping_ratio: 1.5}' \
        --residual-scale 0.2 0.05 --std 0.22 0.05 --on all trajectory gains --episodes 30

Episode i is reset with seed ``seed + i`` and draws its noise from ``numpy.random.default_rng(seed + i)``,
so every cell meets the same episodes and the same noise sequence (scaled by its ``std``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from ...policies import ResidualWrapper

NOISE_TARGETS = ("all", "trajectory", "gains")
"""Which action slices :func:`probe` adds noise to."""


@dataclass(frozen=True)
class ProbeCell:
    """One cell's counts over ``episodes`` episodes; ``mean_length`` in env steps."""

    residual_scale: float
    std: float
    on: str
    episodes: int
    broken: int
    success: int
    mean_length: float


def _noise_mask(env: gym.Env, on: str) -> np.ndarray:
    layout = env.unwrapped.layout
    mask = np.zeros(layout.size, dtype=bool)
    if on in ("all", "trajectory"):
        mask[layout.slices["trajectory"]] = True
    if on in ("all", "gains"):
        mask[layout.trajectory_dim :] = True
    return mask


def check_probe(std: float, on: str = "all", episodes: int = 30) -> None:
    """Raises ValueError: ``std`` negative or not finite, ``episodes`` < 1, or an unknown ``on`` (see :func:`probe`)."""
    if not (np.isfinite(std) and std >= 0.0):
        raise ValueError(f"std must be finite and >= 0, got {std!r}")
    if on not in NOISE_TARGETS:
        raise ValueError(f"on must be one of {list(NOISE_TARGETS)}, got {on!r}")
    if int(episodes) < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes!r}")


def probe(
    env_id: str,
    *,
    gains: str,
    residual_scale: float,
    std: float,
    on: str = "all",
    episodes: int = 30,
    seed: int = 5000,
    env_kwargs: Mapping[str, Any] | None = None,
    gain_origin: str = "fixed",
) -> ProbeCell:
    """Run ``episodes`` episodes of the noisy zero residual action and count breaks and successes.

    Args:
        env_id: a registered env with a scripted baseline and an ``info["broken"]`` flag.
        gains: the env's gains mode (``gym.make`` kwarg).
        residual_scale: the :class:`ResidualWrapper`'s trajectory weight, in (0, 2].
        std: the noise's standard deviation in unit action coordinates, >= 0.
        on: one of :data:`NOISE_TARGETS`.
        episodes: >= 1; episode i is reset with seed ``seed + i``.
        env_kwargs: further ``gym.make`` kwargs.
        gain_origin: the wrapper's ``gain_origin``.

    Raises:
        ValueError: ``std`` negative or not finite, ``episodes`` < 1, or an unknown ``on``; raised before any env
            is built. The wrapper's and the env's own errors pass through.
    """
    check_probe(std, on, episodes)
    env = ResidualWrapper(
        gym.make(env_id, gains=gains, **dict(env_kwargs or {})), residual_scale=residual_scale, gain_origin=gain_origin
    )
    try:
        mask = _noise_mask(env, on)
        broken = success = steps = 0
        for i in range(int(episodes)):
            rng = np.random.default_rng(seed + i)
            env.reset(seed=seed + i)
            done, info = False, {}
            while not done:
                action = np.where(mask, std * rng.standard_normal(mask.size), 0.0)
                _, _, terminated, truncated, info = env.step(np.clip(action, -1.0, 1.0).astype(np.float32))
                done = terminated or truncated
                steps += 1
            broken += bool(info.get("broken", False))
            success += bool(info.get("is_success", False))
    finally:
        env.close()
    return ProbeCell(float(residual_scale), float(std), on, int(episodes), broken, success, steps / int(episodes))
