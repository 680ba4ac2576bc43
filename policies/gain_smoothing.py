"""A low-pass filter on an agent's gain actions, part of the policy (issue 24).

Why (UnitMass-v1, ``docs/training.md``): an off-policy agent's contact-phase gain actions follow its observation
of a force that ripples at 15 Hz, sampled at 20 Hz, so they change from step to step, and every change moves the
spring's equilibrium and breaks the 0.5 s force hold that success needs. Held constant from the first touch, almost
any contact gains its training reached would have succeeded (0.90-0.95 of 20 episodes, against 0.05 for its own
actions), and the same agent with its gain actions filtered at ``alpha`` 0.3 succeeded on 0.80. A filter in the
training loop lets the critic see those holds: with it in UnitMass-v1's ``sbx_sac.yml``, three of three seeds
reached 0.61-0.95 success at 200k env steps, against 0.06-0.08 for the fixed side (``docs/results.md``).

:class:`GainSmoothing` filters only the gain slice of the action (``env.unwrapped.layout``'s slices after the
trajectory); the trajectory passes unchanged. In ``gains="fixed"`` there is no gain slice and the wrapper passes
every action through, so one YAML serves both sides of a comparison.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ..control.exceptions import ImpedanceGymError


class GainSmoothingError(ImpedanceGymError, ValueError):
    """``alpha`` is not in (0, 1]."""


class GainSmoothing(gym.Wrapper):
    """Exponential smoothing of the gain actions: ``g_t = g_{t-1} + alpha (a_t - g_{t-1})``, ``g_0 = a_0``.

    The filter works in the action's own units (each gain in [-1, 1], as the env decodes it) and restarts at each
    ``reset``; ``alpha = 1`` passes actions through.

    Args:
        env: an impedance_gym env (or a wrapper of one) whose ``unwrapped.layout`` gives the action's slices.
        alpha: the filter's weight of the new action per policy step, in (0, 1] (time constant about
            ``1 / alpha`` steps).

    Raises:
        GainSmoothingError: ``alpha`` outside (0, 1] or not finite.
    """

    def __init__(self, env: gym.Env, alpha: float = 0.3) -> None:
        alpha = float(alpha)
        if not (np.isfinite(alpha) and 0.0 < alpha <= 1.0):
            raise GainSmoothingError(f"alpha must be in (0, 1], got {alpha!r}")
        super().__init__(env)
        self.alpha = alpha
        layout = env.unwrapped.layout
        self._gains = slice(layout.trajectory_dim, layout.size)
        self._filtered: np.ndarray | None = None

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        self._filtered = None
        return self.env.reset(**kwargs)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        action = np.array(action, dtype=np.float64)  # a copy: the caller's array is left as it was
        requested = action[self._gains]
        if self._filtered is None or self.alpha == 1.0:
            filtered = requested
        else:
            filtered = self._filtered + self.alpha * (requested - self._filtered)
        action[self._gains] = filtered
        obs, reward, terminated, truncated, info = self.env.step(action.astype(np.float32))
        self._filtered = filtered  # after the env accepted the action: a rejected one leaves the filter as it was
        return obs, reward, terminated, truncated, info
