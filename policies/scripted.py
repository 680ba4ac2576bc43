"""Scripted virtual-trajectory baselines: fixed-gain performance of every task, without RL.

Each baseline moves the virtual trajectory by a hand-written rule and leaves
the gains at the env's fixed gains (``layout.encode`` with no gain given; in
a variable mode they are clipped to the bounds). It has the interface of an
SB3 policy, ``predict(obs, state, episode_start, deterministic) -> (action, None)``,
and reads what it needs from ``env.unwrapped`` (a single, unvectorised env),
never anything the policy could not know (UnitMass's baseline uses the
surface *estimate*, not the true surface).

A task plugs its baseline in with a row in :data:`SCRIPTED_POLICIES` (id ->
``"module:Class"``, imported when asked for) and a class taking the env.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import gymnasium as gym
import numpy as np

from ..control.exceptions import ImpedanceGymError

SCRIPTED_POLICIES: Mapping[str, str] = MappingProxyType(
    {
        "impedance_gym/UnitMass-v0": "impedance_gym.policies.scripted:UnitMassApproachPress",
        "impedance_gym/Reach-v0": "impedance_gym.policies.scripted:ReachPathFollower",
        "impedance_gym/Wipe-v0": "impedance_gym.policies.scripted:WipeSweep",
        "impedance_gym/Door-v0": "impedance_gym.policies.scripted:DoorHookAndPull",
        "impedance_gym/PegInHole-v0": "impedance_gym.policies.scripted:PegAlignAndDescend",
    }
)
"""Scripted baseline of each env id (add a row per task)."""


class NoScriptedPolicyError(ImpedanceGymError, ValueError):
    """No scripted baseline is registered for this env id."""


class ScriptedPolicy:
    """Base of the scripted baselines: ``predict`` returns :meth:`action` for the env's current state.

    Args:
        env: the (single) env the policy acts in; ``env.unwrapped.layout`` is its action layout.
    """

    def __init__(self, env: gym.Env) -> None:
        self.env = env
        self.unwrapped = env.unwrapped
        self.layout = self.unwrapped.layout

    def reset(self) -> None:
        """Called at the start of each episode; a baseline with state between steps (PegInHole's phase) clears it."""

    def action(self) -> np.ndarray:
        """The action for the env's current state, float64 (layout.size,)."""
        raise NotImplementedError

    def predict(
        self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        return self.action().astype(np.float32), None


class UnitMassApproachPress(ScriptedPolicy):
    """UnitMass-v0: move the goal to ``estimate + F / K*``, at full speed, then slowly near the surface.

    The goal is the surface estimate plus the spring deflection that gives the
    middle of the force band at the fixed stiffness. It moves at the largest
    increment until ``margin_sigmas`` standard deviations of the estimate's
    error before the estimate, then at ``slow_speed`` so the impact stays
    below the force limit. With the default env it succeeds when the estimate
    is within about ``band half-width / K*`` of the truth (about 40 % of episodes).

    Args:
        env: a UnitMass-v0 env.
        slow_speed: approach speed near the surface, m/s.
        margin_sigmas: where the slow approach starts, in standard deviations of the estimate's error.
    """

    def __init__(self, env: gym.Env, slow_speed: float = 0.2, margin_sigmas: float = 2.0) -> None:
        super().__init__(env)
        self.slow_speed = float(slow_speed)
        self.margin_sigmas = float(margin_sigmas)
        self.stiffness = float(self.layout.gain_values(self.layout.encode())["K"][0])

    def action(self) -> np.ndarray:
        env, state = self.unwrapped, self.unwrapped.state
        estimate, goal = state["surface_estimate"], state["goal"]
        target = estimate + float(np.mean(env.force_band)) / self.stiffness
        slow_from = estimate - self.margin_sigmas * env.surface_noise
        step = env.max_increment if goal < slow_from else self.slow_speed / env.control_freq
        increment = float(np.clip(target - goal, -step, step))
        return self.layout.encode(trajectory=np.array([increment / env.max_increment]))


class ReachPathFollower(ScriptedPolicy):
    """Reach-v0: put the virtual target on the path point of the next step; hold the orientation.

    Cartesian space only: the translational increment is the distance from
    the current virtual target to the next path point, in units of the env's
    ``trajectory_scale`` (clipped); the rotational increment is zero, so the
    target keeps the start orientation.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        if self.unwrapped.space_name != "cartesian":
            raise ValueError("ReachPathFollower needs space='cartesian'")

    def action(self) -> np.ndarray:
        env = self.unwrapped
        point, _ = env.path((env.elapsed_steps + 1) / env.control_freq)
        increment = (point - env.arm.target.position) / env.trajectory_scale[0]
        trajectory = np.concatenate((np.clip(increment, -1.0, 1.0), np.zeros(3)))
        return self.layout.encode(trajectory=trajectory)


class DoorHookAndPull(ScriptedPolicy):
    """Door-v0: hook the handle from above and pull along the door's arc
    (:func:`impedance_gym.envs.door_v0.scripted_action`, at the env's fixed gains)."""

    def action(self) -> np.ndarray:
        from ..envs.door_v0 import scripted_action

        return scripted_action(self.env)


class WipeSweep(ScriptedPolicy):
    """Wipe-v0: land flat, press ``force`` through the spring, sweep toward the nearest unwiped marker
    (:class:`impedance_gym.envs.wipe_v0.ScriptedWiper`; ``kwargs`` go to it)."""

    def __init__(self, env: gym.Env, **kwargs: Any) -> None:
        from ..envs.wipe_v0 import ScriptedWiper

        super().__init__(env)
        self.wiper = ScriptedWiper(**kwargs)

    def action(self) -> np.ndarray:
        return self.wiper(self.env)


class PegAlignAndDescend(ScriptedPolicy):
    """PegInHole-v0: align over the *observed* hole, then descend under impedance
    (:class:`impedance_gym.envs.peg_in_hole_v0.ScriptedInsertion`, which reads only the observation;
    ``kwargs`` go to it). Its gain slices, if any, sit at the middle of the bounds (unit value 0)."""

    def __init__(self, env: gym.Env, **kwargs: Any) -> None:
        from ..envs.peg_in_hole_v0 import ScriptedInsertion

        super().__init__(env)
        self.insertion = ScriptedInsertion(env, **kwargs)

    def reset(self) -> None:
        self.insertion.reset()

    def predict(
        self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        return self.insertion(obs).astype(np.float32), None


def scripted_policy(env: gym.Env, **kwargs: Any) -> ScriptedPolicy:
    """The scripted baseline registered for ``env``'s id, built on ``env`` (``kwargs`` go to its class).

    Raises:
        NoScriptedPolicyError: ``"no scripted policy for 'x'; registered: [...]"``.
    """
    env_id = env.spec.id if env.spec is not None else None
    if env_id not in SCRIPTED_POLICIES:
        raise NoScriptedPolicyError(f"no scripted policy for {env_id!r}; registered: {sorted(SCRIPTED_POLICIES)}")
    module, _, name = SCRIPTED_POLICIES[env_id].partition(":")
    return getattr(importlib.import_module(module), name)(env, **kwargs)
