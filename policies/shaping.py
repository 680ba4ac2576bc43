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
    """Add ``bonus`` to the reward of the step on which ``info["is_success"]`` first becomes True in an episode,
    and, with ``hold_rate``, ``hold_rate * min(info["hold_time"] / hold_time, 1)`` on every step.

    The hold term is dense credit for the press's continuous time in the force band (``info["hold_time"]``, s,
    which the env resets when the force leaves the band), so a partial hold pays before a whole one is found:
    per-step exploration noise cannot sustain the 10 steps of a different damping a whole hold needs.

    Args:
        env: an env whose ``info`` carries ``is_success`` (every impedance_gym task's).
        bonus: the one-off reward, finite and >= 0 (same unit as the env's reward).
        hold_rate: reward per step at a full hold, finite and >= 0; > 0 needs an env with a ``hold_time``
            attribute (s, the hold success asks for) and ``info["hold_time"]`` (UnitMass-v0/v1).

    ``info["reward/success_bonus"]`` and ``info["reward/hold"]`` are what was paid on the step.

    Raises:
        ShapingError: ``bonus`` or ``hold_rate`` negative or not finite, or ``hold_rate`` > 0 on an env without
            ``hold_time``.
    """

    def __init__(self, env: gym.Env, bonus: float = 20.0, hold_rate: float = 0.0) -> None:
        bonus, hold_rate = float(bonus), float(hold_rate)
        for name, value in (("bonus", bonus), ("hold_rate", hold_rate)):
            if not (np.isfinite(value) and value >= 0.0):
                raise ShapingError(f"{name} must be finite and >= 0, got {value!r}")
        hold_needed = getattr(env.unwrapped, "hold_time", None)
        if hold_rate > 0.0 and not (isinstance(hold_needed, float) and hold_needed > 0.0):
            raise ShapingError(f"hold_rate > 0 needs an env with a hold_time (s); {env.unwrapped} has none")
        super().__init__(env)
        self.bonus = bonus
        self.hold_rate = hold_rate
        self._hold_needed = hold_needed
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
        hold = 0.0
        if self.hold_rate > 0.0:
            hold = self.hold_rate * min(float(info["hold_time"]) / self._hold_needed, 1.0)
        info["reward/hold"] = hold
        return obs, float(reward) + paid + hold, terminated, truncated, info
