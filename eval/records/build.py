"""The configurations of one ``impedance-gym eval`` run, with the grid searches that pick a best fixed stiffness.

:func:`build_configurations` turns the command's arguments into :class:`~impedance_gym.eval.configs.Configuration`
objects: each agent as trained and at the fixed levels, the scripted baseline, an oracle run's two
configurations; with a grid, :func:`grid_search` runs each gain-learning agent and the baseline at every K* of
the grid on held-out seeds (through :func:`~.run.evaluate`) and adds the best one.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd

from ..configs.configuration import (
    AgentConfiguration,
    Configuration,
    ScriptedConfiguration,
    agent_label,
    display_path,
    oracle_configurations,
    stiffness_levels,
)
from ..stats.metrics import METRICS
from .run import evaluate


def grid_search(
    template: Configuration,
    values: list[float],
    seeds: list[int],
    episodes: int,
    metric: str = "return",
    workers: int = 1,
) -> tuple[float, pd.DataFrame]:
    """The fixed K* (N/m) of ``values`` with the best mean ``metric`` for ``template`` (an agent or a baseline)
    on ``seeds`` (held out: not the evaluation seeds), and the grid (K, mean, n), in the order given.

    Ties go to the first value given. ``metric`` must be one of METRICS with a direction.
    """
    if metric not in METRICS or not METRICS[metric].ranked:
        raise ValueError(f"grid metric must be one of {[m for m in METRICS if METRICS[m].ranked]}, got {metric!r}")
    if not values:
        raise ValueError("give at least one grid value")
    candidates = [template.at_stiffness(f"{template.label} K={value:g}", value, "grid") for value in values]
    table, _ = evaluate(candidates, seeds, episodes, workers=workers)
    grid = pd.DataFrame(
        {
            "K": [float(v) for v in values],
            "mean": [float(table.loc[table["label"] == c.label, metric].mean()) for c in candidates],
            "n": [int(table.loc[table["label"] == c.label, metric].notna().sum()) for c in candidates],
        }
    )
    scores = METRICS[metric].key(grid["mean"].to_numpy(dtype=float))
    scores = np.where(np.isfinite(scores), scores, -np.inf)
    return float(grid["K"].iloc[int(np.argmax(scores))]), grid


def build_configurations(
    env_id: str,
    agents: list[str],
    baseline: bool,
    levels: list[str],
    grid: list[float] = (),
    grid_seeds: list[int] = (),
    grid_episodes: int = 10,
    grid_metric: str = "return",
    eval_seeds: list[int] = (),
    workers: int = 1,
    oracle: list[str] = (),
) -> tuple[list[Configuration], dict[str, Any], dict[str, Any]]:
    """The configurations to run, the base env kwargs and the run's notes (models loaded, grid searches).

    Per agent: the agent as trained; if it learns gains, the agent at each fixed level. With ``baseline``:
    the scripted policy at each level (at the env's default fixed K* when no level is given). With a
    ``grid`` of K* values, each gain-learning agent and the baseline also run at the value with the best
    mean ``grid_metric`` over ``grid_episodes`` episodes of each of ``grid_seeds`` ("best fixed"). Each
    ``oracle`` run directory adds its best fixed gains and best schedule (:func:`oracle_configurations`).

    Raises:
        ValueError: an agent trained on another env; nothing to evaluate.
    """
    from ...policies import load

    configs: list[Configuration] = []
    base_kwargs: dict[str, Any] = {}
    notes: dict[str, Any] = {"models": {}, "grid_search": {}}
    searched: list[Configuration] = []
    for source in agents:
        agent = load(source)
        if agent.env_id != env_id:
            raise ValueError(f"agent {source!r} was trained on {agent.env_id!r}, not {env_id!r}")
        label = agent_label(agent, source)
        as_trained = AgentConfiguration(label, str(source), agent_gains=agent.config.gains)
        configs.append(as_trained)
        notes["models"][label] = display_path(agent.path)
        if agent.config.gains != "fixed":
            searched.append(as_trained)
        if not base_kwargs:
            base_kwargs = {k: v for k, v in agent.env_kwargs.items() if k not in ("gains", "fixed_gains")}
        if agent.config.gains != "fixed" and levels:
            env = agent.make_env()
            try:
                values = stiffness_levels(env, levels)
            finally:
                env.close()
            for level, value in values.items():
                configs.append(as_trained.at_stiffness(f"{label} K={value:g} ({level})", value, level))
    if baseline:
        env = gym.make(env_id, **base_kwargs)
        try:
            values = stiffness_levels(env, levels) if levels else {"default": None}
        finally:
            env.close()
        scripted = ScriptedConfiguration("scripted", env_id, env_kwargs=tuple(sorted(base_kwargs.items())))
        for level, value in values.items():
            shown = "default K" if value is None else f"K={value:g}"
            configs.append(
                dataclasses.replace(scripted, label=f"scripted {shown} ({level})", fixed_K=value, level=level)
            )
        searched.append(scripted)
    for run_dir in oracle:
        configs.extend(oracle_configurations(env_id, run_dir))
    if grid:
        if set(grid_seeds) & set(eval_seeds):
            raise ValueError(f"grid seeds {sorted(grid_seeds)} must be held out from the evaluation seeds")
        for template in searched:
            best, table = grid_search(template, list(grid), list(grid_seeds), grid_episodes, grid_metric, workers)
            notes["grid_search"][template.label] = {
                "metric": grid_metric, "seeds": list(grid_seeds), "episodes_per_seed": grid_episodes, "best_K": best,
                "grid": table.to_dict(orient="records"),
            }  # fmt: skip
            same = next(
                (c.label for c in configs if (c.kind, c.source, c.fixed_K) == (template.kind, template.source, best)),
                None,
            )
            notes["grid_search"][template.label]["same_as"] = same
            if same is None:  # else that configuration already is the best fixed one
                configs.append(template.at_stiffness(f"{template.label} K={best:g} (best fixed)", best, "best fixed"))
    if not configs:
        raise ValueError("nothing to evaluate: give --agents and/or --baseline")
    labels = [c.label for c in configs]
    if len(set(labels)) != len(labels):
        raise ValueError(f"two configurations share a label: {labels}")
    return configs, base_kwargs, notes
