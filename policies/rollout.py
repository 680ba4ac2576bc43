"""The one rollout loop: a policy on one env for whole episodes, recorded step by step.

Every evaluation in the package runs episodes through :func:`rollout` (or
:func:`run_episode` for one): ``impedance-gym eval`` and ``demo``, the videos,
the training evaluation (:class:`impedance_gym.train.callbacks.EvaluationCallback`)
and :func:`run_episodes`. Each episode becomes one :class:`EpisodeRecord`: the
per-step arrays every metric of :mod:`impedance_gym.eval.stats.metrics` is computed from.

Seeding rule (:func:`episode_seed`): episode ``i`` of seed ``s`` is reset with
seed ``SEED_STRIDE * s + i`` (``SEED_STRIDE = 1000``), so two policies run with
the same seeds meet the same episodes, and so do two processes.

Success is defined once: ``info["is_success"]`` at the episode's final step
(SB3's convention). Contact force per step is the env's
``info["peak_contact_force"]`` (the peak over the physics steps of that policy
step, N), which every env reports; the force limit is ``env.unwrapped.force_limit``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np

SEED_STRIDE = 1000
"""Episode i of seed s is reset with ``SEED_STRIDE * s + i``; at most this many episodes per seed."""


def episode_seed(seed: int, episode: int) -> int:
    """The reset seed of episode ``episode`` (0-based) of seed ``seed``: ``SEED_STRIDE * seed + episode``.

    Raises:
        ValueError: ``episode`` outside ``[0, SEED_STRIDE)`` (it would meet another seed's episode).
    """
    if not 0 <= episode < SEED_STRIDE:
        raise ValueError(f"episode index must be in [0, {SEED_STRIDE}), got {episode}")
    return SEED_STRIDE * int(seed) + int(episode)


@dataclass(frozen=True)
class EpisodeRecord:
    """One episode, T policy steps (arrays are copied to float64/bool; row t is the state after step t).

    Attributes:
        dt: policy step, s.
        rewards: (T,) step rewards.
        force: (T,) contact force per step, N (see the module docstring).
        success: (T,) ``info["is_success"]`` per step; the episode's success is the last entry.
        force_limit: the task's force limit, N (inf when it has none).
        position: (T, p) end-effector position (m) or UnitMass's q; for jerk.
        stiffness: (T, d) K* diagonal in force (N/m; N·m/rad for rotational or joint axes).
        power: (T,) |tau_cmd · qd|, W (None: energy is NaN).
        force_error: (T,) normal force minus its target, N (Wipe-v0; None elsewhere).
        in_contact: (T,) bool, where force_error counts (None: force above the contact threshold).
        extras: further per-step arrays: ``tank_energy`` (T,), J, when the env reports it (``passivity="tank"``).
        seed: the evaluation seed s (-1 when not run by :func:`rollout`).
        episode: the episode index i within the seed (-1 when not run by :func:`rollout`).
    """

    dt: float
    rewards: np.ndarray
    force: np.ndarray
    success: np.ndarray
    force_limit: float = np.inf
    position: np.ndarray | None = None
    stiffness: np.ndarray | None = None
    power: np.ndarray | None = None
    force_error: np.ndarray | None = None
    in_contact: np.ndarray | None = None
    extras: Mapping[str, Any] = field(default_factory=dict)
    seed: int = -1
    episode: int = -1

    def __post_init__(self) -> None:
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be positive and finite, got {self.dt!r}")
        n = len(np.atleast_1d(self.rewards))
        for name in ("rewards", "force", "success", "position", "stiffness", "power", "force_error", "in_contact"):
            value = getattr(self, name)
            if value is None:
                continue
            dtype = bool if name in ("success", "in_contact") else np.float64
            array = np.array(value, dtype=dtype, copy=True)
            if name in ("position", "stiffness") and array.ndim == 1:
                array = array[:, None]
            if len(array) != n:
                raise ValueError(f"{name} has {len(array)} rows, rewards has {n}")
            object.__setattr__(self, name, array)

    @property
    def steps(self) -> int:
        """T, the number of policy steps."""
        return len(self.rewards)

    @property
    def episode_return(self) -> float:
        """Undiscounted sum of the step rewards."""
        return float(self.rewards.sum())

    @property
    def is_success(self) -> bool:
        """``info["is_success"]`` of the final step (False for an empty episode)."""
        return bool(self.success[-1]) if self.steps else False


def contact_force(info: Mapping[str, Any]) -> float:
    """Contact force of one step's info, N: ``info["peak_contact_force"]``."""
    return float(info["peak_contact_force"])


def force_limit(env: gym.Env) -> float:
    """The task's contact-force limit, N: ``env.unwrapped.force_limit``; inf for a task without one (None)."""
    limit = env.unwrapped.force_limit
    return np.inf if limit is None else float(limit)


def record_from_infos(
    infos: Sequence[Mapping[str, Any]],
    rewards: Sequence[float],
    dt: float,
    force_limit: float = np.inf,
    qd: Sequence[np.ndarray] | None = None,
    seed: int = -1,
    episode: int = -1,
) -> EpisodeRecord:
    """An :class:`EpisodeRecord` from the step infos (not the reset info) and rewards of one episode.

    ``qd`` (one (n_joints,) array per step) supplies joint velocities where the
    info has none (Cartesian arm envs); ``info["qd"]`` wins when present.
    """
    if len(infos) != len(rewards):
        raise ValueError(f"{len(infos)} infos but {len(rewards)} rewards")
    if not infos:
        raise ValueError("an episode needs at least one step")
    first = infos[0]
    position_key = "ee_pos" if "ee_pos" in first else ("q" if "q" in first else None)
    power = None
    if "tau_cmd" in first and ("qd" in first or qd is not None):
        velocities = [info["qd"] for info in infos] if "qd" in first else list(qd)
        power = [abs(float(np.dot(info["tau_cmd"], v))) for info, v in zip(infos, velocities, strict=True)]
    has_error = "force_error" in first
    return EpisodeRecord(
        dt=dt,
        rewards=np.asarray(rewards, dtype=np.float64),
        force=np.array([contact_force(info) for info in infos]),
        success=np.array([bool(info.get("is_success", False)) for info in infos]),
        force_limit=float(force_limit),
        position=np.array([info[position_key] for info in infos]) if position_key else None,
        stiffness=np.array([info["K"] for info in infos]) if "K" in first else None,
        power=None if power is None else np.array(power),
        force_error=np.array([info["force_error"] for info in infos]) if has_error else None,
        in_contact=np.array([bool(info["in_contact"]) for info in infos]) if "in_contact" in first else None,
        extras={"tank_energy": np.array([info["tank_energy"] for info in infos])} if "tank_energy" in first else {},
        seed=seed,
        episode=episode,
    )


StepHook = Callable[[gym.Env], None]
"""Called with the env after the reset and after every step (e.g. to render a frame)."""


def run_episode(
    policy: Any,
    env: gym.Env,
    reset_seed: int | None,
    deterministic: bool = True,
    on_step: StepHook | None = None,
    seed: int = -1,
    episode: int = -1,
) -> EpisodeRecord:
    """One episode of ``policy`` (SB3's ``predict(obs, deterministic=...)``; its ``reset()``, if any, is called
    after the env's) on ``env``, reset with ``reset_seed``; the (seed, episode) labels go into the record.

    Joint velocities for the energy are read from ``env.unwrapped.arm`` when the info has no ``qd``.
    """
    obs, _ = env.reset(seed=reset_seed)
    if hasattr(policy, "reset"):
        policy.reset()
    if on_step is not None:
        on_step(env)
    unwrapped = env.unwrapped
    arm = getattr(unwrapped, "arm", None)
    infos, rewards, velocities, done = [], [], [], False
    while not done:
        action, _ = policy.predict(obs, deterministic=deterministic)
        obs, reward, terminated, truncated, info = env.step(action)
        infos.append(info)
        rewards.append(float(reward))
        if arm is not None and "qd" not in info:
            velocities.append(np.array(unwrapped.data.qvel[arm.dof_ids]))
        if on_step is not None:
            on_step(env)
        done = terminated or truncated
    dt = 1.0 / float(unwrapped.control_freq)
    return record_from_infos(infos, rewards, dt, force_limit(env), velocities or None, seed, episode)


def rollout(
    policy: Any,
    env: gym.Env,
    seeds: Sequence[int],
    episodes: int,
    deterministic: bool = True,
    on_step: StepHook | None = None,
    on_episode: Callable[[EpisodeRecord], None] | None = None,
    start: int = 0,
) -> list[EpisodeRecord]:
    """Episodes ``start .. episodes - 1`` of each seed, in order (seed-major), one :class:`EpisodeRecord` each.

    Episode i of seed s is reset with :func:`episode_seed` ``(s, i)``; ``on_episode`` is called with each
    finished record (progress bars). ``start`` lets several processes split one seed's episodes.

    Raises:
        ValueError: ``episodes`` < 1 or more than :data:`SEED_STRIDE`, or ``start`` outside ``[0, episodes)``.
    """
    if not 1 <= episodes <= SEED_STRIDE:
        raise ValueError(f"episodes per seed must be in [1, {SEED_STRIDE}], got {episodes}")
    if not 0 <= start < episodes:
        raise ValueError(f"start must be in [0, {episodes}), got {start}")
    out = []
    for seed in seeds:
        for episode in range(start, episodes):
            record = run_episode(policy, env, episode_seed(seed, episode), deterministic, on_step, seed, episode)
            if on_episode is not None:
                on_episode(record)
            out.append(record)
    return out


class EpisodeStats(NamedTuple):
    """Per-episode results, in the order run.

    Attributes:
        returns: undiscounted episode returns, (n,).
        lengths: steps per episode, (n,) int.
        successes: ``info["is_success"]`` at each episode's last step, (n,) bool.
    """

    returns: np.ndarray
    lengths: np.ndarray
    successes: np.ndarray

    @classmethod
    def of(cls, records: Sequence[EpisodeRecord]) -> EpisodeStats:
        """Returns, lengths and successes of ``records``."""
        return cls(
            np.array([r.episode_return for r in records]),
            np.array([r.steps for r in records], dtype=int),
            np.array([r.is_success for r in records], dtype=bool),
        )


def run_episodes(policy: Any, env: gym.Env, n_episodes: int, seed: int = 0, deterministic: bool = True) -> EpisodeStats:
    """Returns, lengths and successes of episodes ``0 .. n_episodes - 1`` of ``seed`` (:func:`rollout`'s rule:
    episode i is reset with ``SEED_STRIDE * seed + i``, so two policies run with the same seed meet the same
    episodes)."""
    return EpisodeStats.of(rollout(policy, env, [seed], n_episodes, deterministic))
