"""Residual learning on a scripted baseline: the agent corrects the baseline's trajectory and sets the gains.

The wrapped env's action keeps the base env's layout and ``Box(-1, 1)``.
Its trajectory slice is a *correction* to the task's scripted baseline
(:func:`~impedance_gym.policies.scripted_policy`); its gain slices, if the
mode has any, go to the env as they are::

    trajectory = clip(baseline(obs) + residual_scale * action[trajectory], -1, 1)
    gains      = action[gains]

An all-zero action is the baseline at the middle of the gain bounds, so an
agent starts from a working insertion and learns what to change: where to
deviate from the script and, the question this suite asks, how to schedule
the gains (Johannink et al. 2019, "Residual Reinforcement Learning for Robot
Control"). Used through the training YAML's ``env_wrapper`` entry, so
:meth:`Agent.make_env <impedance_gym.policies.Agent.make_env>` rebuilds it.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from .scripted import scripted_policy


class ResidualWrapper(gym.Wrapper):
    """The agent's trajectory output is added to the task's scripted baseline (see the module docstring).

    Args:
        env: an env with a registered scripted baseline (its ``spec.id`` picks it).
        residual_scale: weight of the agent's trajectory slice, in (0, 2].
        baseline_kwargs: passed to the baseline's class.

    Raises:
        ValueError: ``residual_scale`` out of range.
        NoScriptedPolicyError: no baseline for the env's id.
    """

    def __init__(self, env: gym.Env, residual_scale: float = 0.5, baseline_kwargs: dict[str, Any] | None = None):
        super().__init__(env)
        residual_scale = float(residual_scale)
        if not (np.isfinite(residual_scale) and 0.0 < residual_scale <= 2.0):
            raise ValueError(f"residual_scale must be in (0, 2], got {residual_scale!r}")
        self.residual_scale = residual_scale
        self.baseline = scripted_policy(env, **dict(baseline_kwargs or {}))
        self.layout = env.unwrapped.layout
        self.trajectory = self.layout.slices["trajectory"]
        self._obs: np.ndarray | None = None

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.baseline.reset()
        self._obs = obs
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        # Checked before the baseline runs: a rejected action must not advance the baseline's state either.
        combined = self.layout.check(action)
        if self._obs is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        base, _ = self.baseline.predict(self._obs, deterministic=True)
        combined[self.trajectory] = np.clip(
            np.asarray(base, dtype=np.float64)[self.trajectory] + self.residual_scale * combined[self.trajectory],
            -1.0,
            1.0,
        )
        obs, reward, terminated, truncated, info = self.env.step(combined)
        self._obs = obs
        return obs, reward, terminated, truncated, info

