"""Configurations to compare (learned gains, fixed gains, scripted baselines) and their rollouts.

A :class:`Configuration` is a policy plus how to build its env:

* ``agent`` — a trained agent (:func:`impedance_gym.policies.load`: a shipped
  name or a run/agent folder) with its own gains (variable or fixed, as trained);
* ``agent`` with ``fixed_K`` — the same agent with its gain outputs replaced by
  constants (:class:`~impedance_gym.policies.FixedGainsWrapper`: K* from
  :func:`stiffness_vector`, the damping ratio and M* at the env's default fixed gains);
* ``baseline`` — the task's scripted policy
  (:func:`~impedance_gym.policies.scripted_policy`) in a ``gains="fixed"`` env
  with ``fixed_gains={"K": stiffness_vector(...)}`` (the env's default when None).

``fixed_K`` is the stiffness of the first axis (N/m, or N·m/rad in joint
space); every axis gets the env's default fixed K* scaled by the same factor,
so a Cartesian level keeps the default ratio of rotational to translational
stiffness. For an agent each axis is clipped to its ``gain_bounds`` (the
wrapper can only hold gains within them); a baseline's fixed gains are not.

Named fixed-stiffness levels (:func:`stiffness_levels`): ``medium`` is the
env's default fixed K*, ``low`` a third of it and ``high`` three times it,
each clipped to the env's ``gain_bounds["K"]``; a number is taken as K* in N/m
(or N·m/rad), applied to every axis.

Episodes: ``episodes`` per evaluation seed; episode i of seed s is reset with
seed ``1000 * s + i``, so every configuration meets the same episodes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd

from .metrics import EpisodeRecord, episode_metrics, record_from_infos, stiffness_profile

SEED_STRIDE = 1000
"""Episode i of evaluation seed s is reset with ``SEED_STRIDE * s + i``."""

LEVEL_FACTORS = {"low": 1.0 / 3.0, "medium": 1.0, "high": 3.0}
"""Named fixed-stiffness levels as multiples of the env's default fixed K*."""


@dataclass(frozen=True)
class Configuration:
    """One thing to evaluate.

    Attributes:
        label: its name in tables and plots.
        kind: ``"agent"`` or ``"baseline"``.
        source: the agent's name or folder (``"agent"``), or the env id (``"baseline"``).
        fixed_K: the constant stiffness (scalar, N/m) or None (the agent's own gains; the env's default fixed K*).
        level: the level name it came from (``"low"``, ``"medium"``, ``"high"``, a number as text) or "".
        env_kwargs: extra ``gym.make`` keyword arguments; for an agent they update the ones it was trained with
            (e.g. ``mass_scale`` or ``sensor`` for a robustness study).
        agent_gains: the gains mode the agent was trained in (agents only).
    """

    label: str
    kind: str
    source: str
    fixed_K: float | None = None
    level: str = ""
    env_kwargs: tuple[tuple[str, Any], ...] = ()
    agent_gains: str = ""

    @property
    def gains(self) -> str:
        """``"learned"`` (an agent's own variable gains), ``"fixed (trained)"`` (an agent trained with fixed
        gains, run as trained) or ``"fixed"`` (gains held here)."""
        if self.kind == "agent" and self.fixed_K is None:
            return "fixed (trained)" if self.agent_gains == "fixed" else "learned"
        return "fixed"


def default_fixed_stiffness(env: gym.Env) -> tuple[float, float, float]:
    """(default fixed K*, lower bound, upper bound) on the first axis, N/m."""
    layout = env.unwrapped.layout
    low, high = layout.bounds.K
    return float(layout.fixed.K[0]), float(low[0]), float(high[0])


def stiffness_vector(env: gym.Env, first_axis: float, clip: bool) -> np.ndarray:
    """Per-axis K* whose first axis is ``first_axis``: the env's default fixed K* scaled by one factor, (d,).

    With ``clip``, each axis is clipped to the env's ``gain_bounds["K"]``.
    """
    layout = env.unwrapped.layout
    default = np.asarray(layout.fixed.K, dtype=float)
    values = default * (float(first_axis) / default[0])
    if clip:
        low, high = layout.bounds.K
        values = np.clip(values, low, high)
    return values


def stiffness_levels(env: gym.Env, levels: list[str]) -> dict[str, float]:
    """Level name -> K* (N/m) for ``env`` (see the module docstring); numbers pass through unclipped.

    Raises:
        ValueError: a name that is neither a level nor a number.
    """
    fixed, low, high = default_fixed_stiffness(env)
    out = {}
    for level in levels:
        if level in LEVEL_FACTORS:
            out[level] = float(np.clip(fixed * LEVEL_FACTORS[level], low, high))
        else:
            try:
                out[level] = float(level)
            except ValueError:
                raise ValueError(
                    f"fixed gain level must be one of {list(LEVEL_FACTORS)} or a number, got {level!r}"
                ) from None
    return out


def agent_label(agent: Any, source: str) -> str:
    """``<folder name> (<gains mode>)``, e.g. ``variable_kd_seed0 (variable_kd)``."""
    return f"{Path(str(source)).name} ({agent.config.gains})"


def _control_freq(env: gym.Env) -> float:
    return float(env.unwrapped.control_freq)


def _force_limit(env: gym.Env) -> float:
    unwrapped = env.unwrapped
    if hasattr(unwrapped, "force_limit"):  # every id has it since issue 10; None: the task has no limit
        return np.inf if unwrapped.force_limit is None else float(unwrapped.force_limit)
    module = __import__(type(unwrapped).__module__, fromlist=["FORCE_LIMIT"])
    return float(getattr(module, "FORCE_LIMIT", np.inf))


def run_configuration_episodes(
    policy: Any, env: gym.Env, seeds: list[int], episodes: int, deterministic: bool = True
) -> list[tuple[int, int, EpisodeRecord]]:
    """(seed, episode, record) of every episode; joint velocities are read from the arm when info lacks ``qd``."""
    dt = 1.0 / _control_freq(env)
    limit = _force_limit(env)
    arm = getattr(env.unwrapped, "arm", None)
    out = []
    for seed in seeds:
        for episode in range(episodes):
            obs, _ = env.reset(seed=SEED_STRIDE * seed + episode)
            if hasattr(policy, "reset"):
                policy.reset()
            infos, rewards, velocities, done = [], [], [], False
            while not done:
                action, _ = policy.predict(obs, deterministic=deterministic)
                obs, reward, terminated, truncated, info = env.step(action)
                infos.append(info)
                rewards.append(float(reward))
                if arm is not None and "qd" not in info:
                    velocities.append(np.array(env.unwrapped.data.qvel[arm.dof_ids]))
                done = terminated or truncated
            out.append((seed, episode, record_from_infos(infos, rewards, dt, limit, velocities or None)))
    return out


def build(config: Configuration) -> tuple[Any, gym.Env]:
    """(policy, env) of a configuration."""
    if config.kind == "agent":
        from ..policies import FixedGainsWrapper, load

        agent = load(config.source)
        env = agent.make_env(**dict(config.env_kwargs))
        if config.fixed_K is not None:
            default = env.unwrapped.layout.fixed
            variable = env.unwrapped.layout.variable_gains
            extra = {key: getattr(default, key) for key in ("damping_ratio", "M") if key in variable}
            env = FixedGainsWrapper(env, K=stiffness_vector(env, config.fixed_K, clip=True), **extra)
        return agent, env
    if config.kind == "baseline":
        from ..policies import scripted_policy

        kwargs = dict(config.env_kwargs)
        kwargs["gains"] = "fixed"
        if config.fixed_K is not None:
            probe = gym.make(config.source, **kwargs)  # the default fixed gains the level scales
            try:
                stiffness = stiffness_vector(probe, config.fixed_K, clip=False)
            finally:
                probe.close()
            kwargs["fixed_gains"] = {**kwargs.get("fixed_gains", {}), "K": stiffness.tolist()}
        env = gym.make(config.source, **kwargs)
        return scripted_policy(env), env
    raise ValueError(f"kind must be 'agent' or 'baseline', got {config.kind!r}")


def evaluate(
    configs: list[Configuration], seeds: list[int], episodes: int
) -> tuple[pd.DataFrame, dict[str, list[EpisodeRecord]]]:
    """Run every configuration: (one row per episode: label, kind, gains, fixed_K, seed, episode, steps, metrics;
    label -> its records in run order)."""
    rows, records = [], {}
    for config in configs:
        policy, env = build(config)
        try:
            runs = run_configuration_episodes(policy, env, seeds, episodes)
        finally:
            env.close()
        records[config.label] = [record for _, _, record in runs]
        for seed, episode, record in runs:
            rows.append(
                {
                    "label": config.label,
                    "kind": config.kind,
                    "gains": config.gains,
                    "level": config.level,
                    "fixed_K": np.nan if config.fixed_K is None else config.fixed_K,
                    "seed": seed,
                    "episode": episode,
                    "steps": record.steps,
                    **episode_metrics(record),
                }
            )
    return pd.DataFrame(rows), records


def profiles(records: dict[str, list[EpisodeRecord]]) -> dict[str, dict[str, list[float]]]:
    """label -> {"time", "stiffness", "force"} of its first episode (s, N/m, N), for plots and JSON."""
    out = {}
    for label, runs in records.items():
        record = runs[0]
        out[label] = {
            "time": list(np.arange(1, record.steps + 1) * record.dt),
            "stiffness": [float(v) for v in stiffness_profile(record)],
            "force": [float(v) for v in record.force],
        }
    return out


def grid_search(
    template: Configuration, values: list[float], seeds: list[int], episodes: int, metric: str = "return"
) -> tuple[float, pd.DataFrame]:
    """The fixed K* (N/m) of ``values`` with the best mean ``metric`` for ``template`` (an agent or a baseline)
    on ``seeds`` (held out: not the evaluation seeds), and the grid (K, mean, n), in the order given.

    Ties go to the first value given. ``metric`` must be one of METRICS with a direction.
    """
    from .metrics import DESCRIPTIVE, METRICS

    if metric not in METRICS or metric in DESCRIPTIVE:
        raise ValueError(f"grid metric must be one of {[m for m in METRICS if m not in DESCRIPTIVE]}, got {metric!r}")
    if not values:
        raise ValueError("give at least one grid value")
    candidates = [
        Configuration(f"{template.label} K={value:g}", template.kind, template.source, float(value), "grid",
                      template.env_kwargs)
        for value in values
    ]  # fmt: skip
    table, _ = evaluate(candidates, seeds, episodes)
    grid = pd.DataFrame(
        {
            "K": [float(v) for v in values],
            "mean": [float(table.loc[table["label"] == c.label, metric].mean()) for c in candidates],
            "n": [int(table.loc[table["label"] == c.label, metric].notna().sum()) for c in candidates],
        }
    )
    higher = METRICS[metric][1]
    scores = grid["mean"].to_numpy(dtype=float)
    scores = np.where(np.isfinite(scores), scores if higher else -scores, -np.inf)
    return float(grid["K"].iloc[int(np.argmax(scores))]), grid
