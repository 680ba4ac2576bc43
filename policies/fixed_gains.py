"""Holding some of an agent's gains constant: its trajectory is kept, its gain outputs are replaced.

This is the ablation "the same agent, with fixed gains": the agent still
outputs a full action, and the stiffness, damping-ratio or inertia slices
(:class:`~impedance_gym.envs.action_space.ActionLayout`) are overwritten with
the unit-coordinate encoding of constants in physical units. Only gains the
mode decodes can be held (others are fixed already), and a constant must lie
within the env's ``gain_bounds``: outside them the encoding would saturate
and the gain would silently differ from the one asked for. (A baseline
outside the bounds is a ``gains="fixed"`` env with ``fixed_gains``.)
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ..envs.action_space import ActionLayout

_SLICE = {"K": "stiffness", "damping_ratio": "damping_ratio", "M": "inertia"}


def gain_overrides(layout: ActionLayout, **gains: Any) -> list[tuple[slice, np.ndarray]]:
    """The action slices and unit values that hold ``gains`` (``K``, ``damping_ratio``, ``M``; scalars or (d,)).

    Raises:
        ValueError: no gain given; a gain the mode does not decode
            (``"M is not part of the action in gains mode 'variable_kd'"``); a
            value outside the bounds (``"K = 5000 is outside gain_bounds['K'] [10, 3000] on axis 0"``).
    """
    given = {key: value for key, value in gains.items() if value is not None}
    unknown = sorted(set(given) - set(_SLICE))
    if unknown:
        raise ValueError(f"unknown gains {unknown}; valid keys are {list(_SLICE)}")
    if not given:
        raise ValueError("give at least one of K, damping_ratio, M to hold")
    encoded = layout.encode(**given)  # raises if the mode does not decode a given gain
    decoded = layout.gain_values(encoded)
    for key, value in given.items():
        wanted = np.broadcast_to(np.asarray(value, dtype=np.float64), decoded[key].shape)
        low, high = getattr(layout.bounds, key)
        outside = (wanted < low * (1 - 1e-9)) | (wanted > high * (1 + 1e-9))
        if outside.any():
            i = int(np.flatnonzero(outside)[0])
            raise ValueError(
                f"{key} = {wanted[i]:.6g} is outside gain_bounds[{key!r}] [{low[i]:.6g}, {high[i]:.6g}] on axis {i}"
            )
    return [(layout.slices[_SLICE[key]], encoded[layout.slices[_SLICE[key]]]) for key in given]


def apply_overrides(action: np.ndarray, overrides: list[tuple[slice, np.ndarray]]) -> np.ndarray:
    """A copy of ``action`` (one action or a batch, last axis the action) with the slices overwritten."""
    out = np.array(action, copy=True)
    for where, values in overrides:
        out[..., where] = values
    return out


class FixedGainsWrapper(gym.ActionWrapper):
    """Env wrapper: the gain slices of every action are replaced by the encoding of constant gains.

    Example::

        env = FixedGainsWrapper(agent.make_env(), K=500.0)   # the agent's trajectory and damping, K* = 500

    Args:
        env: an impedance_gym env (``env.unwrapped.layout``).
        K, damping_ratio, M: constants in physical units (scalar or per axis); None leaves that gain to the agent.

    Raises:
        ValueError: see :func:`gain_overrides`.
    """

    def __init__(self, env: gym.Env, K: Any = None, damping_ratio: Any = None, M: Any = None) -> None:
        super().__init__(env)
        self.layout: ActionLayout = env.unwrapped.layout
        self.overrides = gain_overrides(self.layout, K=K, damping_ratio=damping_ratio, M=M)

    def action(self, action: np.ndarray) -> np.ndarray:
        return apply_overrides(action, self.overrides)


class FixedGainsPolicy:
    """Policy wrapper with the same effect as :class:`FixedGainsWrapper`, for vectorised envs or raw loops.

    Args:
        policy: anything with SB3's ``predict(obs, state, episode_start, deterministic)``.
        layout: the env's action layout.
        K, damping_ratio, M: as for :class:`FixedGainsWrapper`.
    """

    def __init__(
        self, policy: Any, layout: ActionLayout, K: Any = None, damping_ratio: Any = None, M: Any = None
    ) -> None:
        self.policy = policy
        self.overrides = gain_overrides(layout, K=K, damping_ratio=damping_ratio, M=M)

    def reset(self) -> None:
        """Start of an episode: passed on to the wrapped policy (a stateful baseline, e.g. PegInHole's, needs it)."""
        if hasattr(self.policy, "reset"):
            self.policy.reset()

    def predict(
        self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        action, state = self.policy.predict(obs, state, episode_start, deterministic)
        return apply_overrides(action, self.overrides), state
