"""Training-reward shaping that both sides of a comparison share: a one-off bonus when the episode succeeds.

Why (issue 24, UnitMass-v1): the task's reward barely tells a success from a failure in contact. Its ``force``
term is the mean over the physics substeps of a kernel that is 1 in the band and ``exp(-0.5 (d / w)^2)`` outside,
so a press whose 15 Hz ripple leaves the band by a fraction of a newton (success impossible: the band must hold
continuously for 0.5 s) still earns about 0.96 of it. On 20 episodes of evaluation seed 30, the hand schedule
(success 1.00) earned a force term of 53.5 per episode and the scripted baseline at the best fixed gains (success
0.05) 53.2 (``docs/training.md``). A learner maximising that return has almost nothing to climb from "stiff in
free motion" to "soft and lightly damped in contact". :class:`SuccessBonus` pays ``bonus`` once, on the step where
``info["is_success"]`` turns True (the hold latches it), so the success the evaluation counts is in the return.

It is an ``env_wrapper`` of the training YAML, so a fixed-gain and a learned-gain agent of that YAML train on the
same reward; :meth:`Agent.make_env <impedance_gym.policies.Agent.make_env>` rebuilds it, which changes returns
but not success, the evaluation's headline metric.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ..control.exceptions import ImpedanceGymError


class ShapingError(ImpedanceGymError, ValueError):
    """A shaping wrapper's argument is out of range."""


class SuccessBonus(gym.Wrapper):
    """Add ``bonus`` to the reward of the step on which ``info["is_success"]`` first becomes True in an episode.

    Args:
        env: an env whose ``info`` carries ``is_success`` (every impedance_gym task's).
        bonus: the one-off reward, finite and >= 0 (same unit as the env's reward).

    ``info["reward/success_bonus"]`` is the bonus paid on that step (0 on others).

    Raises:
        ShapingError: ``bonus`` negative or not finite.
    """

    def __init__(self, env: gym.Env, bonus: float = 20.0) -> None:
        bonus = float(bonus)
        if not (np.isfinite(bonus) and bonus >= 0.0):
            raise ShapingError(f"bonus must be finite and >= 0, got {bonus!r}")
        super().__init__(env)
        self.bonus = bonus
        self._paid = False

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        self._paid = False
        return self.env.reset(**kwargs)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        paid = 0.0
        if not self._paid and bool(info.get("is_success", False)):
            self._paid, paid = True, self.bonus
        info["reward/success_bonus"] = paid
        return obs, float(reward) + paid, terminated, truncated, info
