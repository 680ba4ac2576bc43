"""Residual learning on a scripted baseline: the agent corrects the baseline's trajectory and sets the gains.

The wrapped env's action keeps the base env's layout and ``Box(-1, 1)``.
Its trajectory slice is a *correction* to the task's scripted baseline
(:func:`~impedance_gym.policies.scripted_policy`); its gain slices, if the
mode has any, go to the env as they are (``gain_origin="middle"``, the default)
or re-centred on the env's fixed gains (``gain_origin="fixed"``)::

    trajectory = clip(baseline(obs) + residual_scale * action[trajectory], -1, 1)
    gains      = action[gains]                                        # "middle"
    gains      = f + action[gains] * (1 - f if action >= 0 else 1 + f)  # "fixed"

with ``f`` the fixed gains in unit coordinates (``layout.encode()``; on an arm
env, whose M bounds are ratios of its ``inertia_scale``, M's ``f`` is the fixed
M* in force, ``fixed_gains_in_force()``, over the current ``inertia_scale``,
each step, saturating at the ratio bounds): piecewise linear, so ``-1``, ``0``
and ``1`` give the lower bound, the fixed gains and the upper bound. An all-zero
action is the baseline at the middle of the gain bounds ("middle") or at the
fixed gains ("fixed": a gain-learning agent then starts where a fixed-gain agent
of the same env kwargs is, the like-for-like start of issue 13's comparison), so
an agent starts from a working insertion and learns what to change: where to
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

GAIN_ORIGINS = ("middle", "fixed")
"""What an all-zero gain action decodes to under :class:`ResidualWrapper`."""


class ResidualWrapper(gym.Wrapper):
    """The agent's trajectory output is added to the task's scripted baseline (see the module docstring).

    Args:
        env: an env with a registered scripted baseline (its ``spec.id`` picks it).
        residual_scale: weight of the agent's trajectory slice, in (0, 2].
        baseline_kwargs: passed to the baseline's class.
        gain_origin: what an all-zero gain action decodes to: ``"middle"`` of the bounds or the env's
            ``"fixed"`` gains (see the module docstring).

    Raises:
        ValueError: ``residual_scale`` out of range, or an unknown ``gain_origin``.
        NoScriptedPolicyError: no baseline for the env's id.
    """

    def __init__(
        self,
        env: gym.Env,
        residual_scale: float = 0.5,
        baseline_kwargs: dict[str, Any] | None = None,
        gain_origin: str = "middle",
    ):
        residual_scale = float(residual_scale)
        if not (np.isfinite(residual_scale) and 0.0 < residual_scale <= 2.0):
            raise ValueError(f"residual_scale must be in (0, 2], got {residual_scale!r}")
        if gain_origin not in GAIN_ORIGINS:
            raise ValueError(f"gain_origin must be one of {list(GAIN_ORIGINS)}, got {gain_origin!r}")
        super().__init__(env)
        self.residual_scale = residual_scale
        self.gain_origin = gain_origin
        self.baseline = scripted_policy(env, **dict(baseline_kwargs or {}))
        self.layout = env.unwrapped.layout
        self.trajectory = self.layout.slices["trajectory"]
        gains = np.zeros(self.layout.size, dtype=bool)
        gains[self.layout.trajectory_dim :] = True
        self._gain_mask = gains
        self._gain_origin_unit = self.layout.encode() if gain_origin == "fixed" else None
        # An arm env's M bounds are multiples of its inertia_scale, which moves with the state, while the fixed
        # M* is absolute and floored: its origin is re-encoded each step, else a zero M action is not the fixed M*.
        self._relative_inertia = (
            gain_origin == "fixed" and "M" in self.layout.variable_gains and env.unwrapped.inertia_scale is not None
        )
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
        if self._gain_origin_unit is not None:
            origin = self._gain_origin_unit
            if self._relative_inertia:
                base = self.env.unwrapped
                origin = self.layout.encode(M=base.fixed_gains_in_force()["M"] / base.inertia_scale)
            f, a = origin[self._gain_mask], combined[self._gain_mask]
            combined[self._gain_mask] = f + a * np.where(a >= 0.0, 1.0 - f, 1.0 + f)
        obs, reward, terminated, truncated, info = self.env.step(combined)
        self._obs = obs
        return obs, reward, terminated, truncated, info
