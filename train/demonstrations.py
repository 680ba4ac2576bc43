"""Demonstrations for off-policy learning: the task's scripted baseline at the fixed gains (issue 24, RLPD).

RLPD (Ball et al. 2023) and SERL (Luo et al. 2024) learn from few env steps by seeding the replay buffer
with demonstrations and drawing every batch half from them, half from online data. Here:

* the demonstrations are episodes of the task's scripted baseline (its card's ``scripted_policy``) at the
  fixed gains the fixed side holds, so a learned-gain agent never sees varied gains and must discover
  them;
* both sides get the same episodes (the same reset seeds and the same trajectory): in ``gains="fixed"``
  the demonstration action is the trajectory alone, in a variable mode the trajectory plus the fixed gains
  encoded (the baseline's own action), and under a :class:`~impedance_gym.policies.ResidualWrapper` with
  ``gain_origin="fixed"`` it is the zero residual, which applies exactly the fixed agent's gains in force
  (with ``gain_origin="middle"``, the zero trajectory residual and the fixed gains encoded);
* :class:`DemoReplayBuffer` keeps them apart from the online data and samples ``demo_ratio`` of each batch
  from them (0.5: RLPD's symmetric sampling);
* with ``n_steps > 1`` both parts return SB3's uncorrected n-step returns
  (:class:`~stable_baselines3.common.buffers.NStepReplayBuffer`'s arithmetic), so the value of an exploratory
  deviation held over several steps reaches the critic as what it earned, not as the current policy's value.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.buffers import NStepReplayBuffer, ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from ..control.exceptions import ImpedanceGymError
from ..envs.task_card import find_card, task_cards


class DemonstrationError(ImpedanceGymError, ValueError):
    """Demonstrations that cannot be made for this run (the message says why)."""


class NoDemonstrationSourceError(DemonstrationError):
    """The task's card names no scripted baseline to demonstrate with."""


def check_demonstration_source(env_id: str) -> str:
    """``env_id`` if its task card names a scripted baseline (checked before any env is built).

    Raises:
        NoDemonstrationSourceError: ``"no demonstration source for 'x': its task card names no scripted
            baseline; tasks with one: [...]"``.
    """
    card = find_card(env_id)
    if card is None or card.scripted_policy is None:
        sources = sorted(card.id for card in task_cards() if card.scripted_policy is not None)
        raise NoDemonstrationSourceError(
            f"no demonstration source for {env_id!r}: its task card names no scripted baseline; tasks with one: "
            f"{sources}"
        )
    return env_id


class Transition(NamedTuple):
    """One demonstration step in the agent's spaces: obs and next_obs (obs_dim,), action (act_dim,)."""

    obs: np.ndarray
    next_obs: np.ndarray
    action: np.ndarray
    reward: float
    terminated: bool
    truncated: bool


def _residual_wrapper(env: gym.Env) -> Any:
    from ..policies.residual import ResidualWrapper

    while isinstance(env, gym.Wrapper):
        if isinstance(env, ResidualWrapper):
            return env
        env = env.env
    return None


def demonstration_policy(env: gym.Env) -> Any:
    """A function ``obs -> action`` in ``env``'s action space that replays the scripted baseline at the fixed
    gains (see the module).

    Raises:
        NoDemonstrationSourceError: the id has no scripted baseline.
    """
    from ..policies.scripted import scripted_policy

    check_demonstration_source(env.spec.id if env.spec is not None else None)
    residual = _residual_wrapper(env)
    base = env.unwrapped
    layout = base.layout
    relative_inertia = "M" in layout.variable_gains and base.inertia_scale is not None
    if residual is not None:
        if residual.gain_origin == "fixed":
            zero = np.zeros(env.action_space.shape)
            return lambda obs: zero

        # gain_origin "middle": the gain slice reaches the env as it is, so the zero residual and the fixed
        # gains encoded (the trajectory slice of encode() is 0)
        def residual_act(obs: np.ndarray) -> np.ndarray:
            if relative_inertia:
                return layout.encode(M=base.fixed_gains_in_force()["M"] / base.inertia_scale)
            return layout.encode()

        return residual_act
    baseline = scripted_policy(env)
    baseline.reset()

    def act(obs: np.ndarray) -> np.ndarray:
        # The baseline's trajectory as its predict gives it (float32, as a policy's and as ResidualWrapper's
        # base: a guarded baseline's thresholds see the same numbers) with the fixed gains in force (some
        # baselines hold other gains in a variable mode), encoded in float64 so they decode to the fixed side's.
        trajectory = baseline.predict(obs, deterministic=True)[0][: layout.trajectory_dim]
        if relative_inertia:  # M* bounds are multiples of the arm's inertia, which moves with the state
            return layout.encode(trajectory, M=base.fixed_gains_in_force()["M"] / base.inertia_scale)
        return layout.encode(trajectory)

    return act


def collect_demonstrations(env: gym.Env, episodes: int, seeds: Sequence[int]) -> list[Transition]:
    """``episodes`` demonstration episodes on ``env`` (a single env built as the training envs are), reset with
    ``seeds[i]``.

    Raises:
        DemonstrationError: ``episodes`` < 1 or fewer seeds than episodes; see :func:`demonstration_policy`.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise DemonstrationError(f"demonstration episodes must be an integer >= 1, got {episodes!r}")
    if len(seeds) < episodes:
        raise DemonstrationError(f"{episodes} demonstration episodes need as many seeds, got {len(seeds)}")
    transitions = []
    for seed in seeds[:episodes]:
        obs, _ = env.reset(seed=int(seed))
        act = demonstration_policy(env)  # a fresh baseline per episode: its phase starts over
        done = False
        while not done:
            action = act(obs)
            next_obs, reward, terminated, truncated, _ = env.step(action)
            stored = action.astype(env.action_space.dtype)  # what a policy of this space could have output
            transitions.append(Transition(obs, next_obs, stored, float(reward), bool(terminated), bool(truncated)))
            obs, done = next_obs, terminated or truncated
    return transitions


class DemoReplayBuffer(ReplayBuffer):
    """SB3's ``ReplayBuffer`` whose batches draw ``demo_ratio`` of their transitions from a separate buffer of
    demonstrations (RLPD's symmetric sampling at 0.5); online data fills the rest (all demonstrations until
    there is online data; all online data if there are no demonstrations).

    Args:
        demo_ratio: the share of each batch drawn from the demonstrations, in [0, 1].
        demo_size: the demonstration buffer's capacity, transitions.
        n_steps: the return's horizon, steps (1: one-step TD targets, as ``ReplayBuffer``; > 1: SB3's n-step
            returns, discounted by ``gamma``, cut at episode ends, with ``discounts`` = gamma^k in the samples).
        gamma: the algorithm's discount (used only with ``n_steps > 1``).
        (the rest as ``ReplayBuffer``)

    Raises:
        DemonstrationError: ``demo_ratio`` outside [0, 1], ``n_steps`` not an integer >= 1, or ``gamma`` outside
            (0, 1].
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: gym.spaces.Space,
        action_space: gym.spaces.Space,
        device: Any = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        demo_ratio: float = 0.5,
        demo_size: int = 50_000,
        n_steps: int = 1,
        gamma: float = 0.99,
    ) -> None:
        if not 0.0 <= float(demo_ratio) <= 1.0:
            raise DemonstrationError(f"demo_ratio must be in [0, 1], got {demo_ratio!r}")
        if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 1:
            raise DemonstrationError(f"n_steps must be an integer >= 1, got {n_steps!r}")
        if not 0.0 < float(gamma) <= 1.0:
            raise DemonstrationError(f"gamma must be in (0, 1], got {gamma!r}")
        super().__init__(
            buffer_size, observation_space, action_space, device, n_envs, optimize_memory_usage,
            handle_timeout_termination,
        )  # fmt: skip
        self.demo_ratio = float(demo_ratio)
        self.n_steps, self.gamma = n_steps, float(gamma)
        n_step = {"n_steps": n_steps, "gamma": self.gamma} if n_steps > 1 else {}
        self.demos = (NStepReplayBuffer if n_steps > 1 else ReplayBuffer)(
            demo_size, observation_space, action_space, device, 1, False, handle_timeout_termination, **n_step
        )

    def add_demonstrations(self, transitions: Sequence[Transition]) -> None:
        """Store ``transitions``; a truncated step is stored as not done (it bootstraps, as SB3 does)."""
        for t in transitions:
            infos = [{"TimeLimit.truncated": t.truncated and not t.terminated}]
            done = np.array([t.terminated or t.truncated])
            self.demos.add(t.obs[None], t.next_obs[None], t.action[None], np.array([t.reward]), done, infos)

    def _get_samples(self, batch_inds: np.ndarray, env: Any = None) -> ReplayBufferSamples:
        if self.n_steps > 1:  # the same arithmetic as SB3's NStepReplayBuffer, on this buffer's arrays
            return NStepReplayBuffer._get_samples(self, batch_inds, env)  # type: ignore[arg-type]
        return super()._get_samples(batch_inds, env)

    def sample(self, batch_size: int, env: Any = None) -> ReplayBufferSamples:
        n_demo = round(batch_size * self.demo_ratio) if self.demos.size() else 0
        if self.size() == 0:
            n_demo = batch_size
        if n_demo == 0:
            return super().sample(batch_size, env)
        demos = self.demos.sample(n_demo, env)
        if n_demo == batch_size:
            return demos
        online = super().sample(batch_size - n_demo, env)
        order = torch.from_numpy(interleaving(batch_size, n_demo))
        return ReplayBufferSamples(
            *(None if a is None else torch.cat((a, b))[order] for a, b in zip(demos, online, strict=True))
        )


def interleaving(batch_size: int, n_demo: int) -> np.ndarray:
    """The order (batch_size,) that spreads ``n_demo`` demonstrations (indices ``0..n_demo-1`` of a batch that
    holds them first) evenly among the online transitions (indices ``n_demo..``).

    sbx draws the batches of its fused updates as one sample and slices it into consecutive minibatches;
    with demonstrations first, its first updates would see only demonstrations and its last only online
    data. Here slot ``i`` holds a demonstration when ``floor((i + 1) r) > floor(i r)``, ``r = n_demo /
    batch_size``, so every minibatch of ``m`` consecutive slots from a multiple of ``m`` holds exactly
    ``m r`` demonstrations whenever ``m r`` is a whole number (RLPD's 50/50 in every update).
    """
    slots = np.arange(batch_size + 1) * n_demo // batch_size
    is_demo = np.diff(slots) > 0
    order = np.empty(batch_size, dtype=np.int64)
    order[is_demo] = np.arange(n_demo)
    order[~is_demo] = n_demo + np.arange(batch_size - n_demo)
    return order
