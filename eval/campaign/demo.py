"""``impedance-gym demo``: the best shipped learned-gain agent of a task against fixed gains, with the report.

Three configurations, one per family, and many episodes of each (rather than
many configurations and few episodes: with 4 episodes per configuration no
difference can be significant):

* the best shipped agent that learns its gains (highest ``mean_reward`` in
  training's own evaluation, ``agent.json``; none of the demo's evaluation
  episodes is used to pick it), among those with a fixed-gain agent of the
  same algorithm and budget;
* the best fixed-gain agent of that budget, picked the same way;
* the scripted baseline at the fixed stiffness ``level`` (default ``medium``,
  the env's default fixed K*).

Each runs ``episodes`` episodes of each seed (episode i of seed s is reset with
seed ``1000 * s + i``) in ``workers`` processes; then the run directory of
:func:`impedance_gym.eval.report.pipeline.run_eval` is written (report.md, report.html,
headline.png, metrics, plots). Nothing is trained and nothing is downloaded.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym

from ...policies import AgentSpec, pretrained
from ...policies.artifacts import pretrained_root
from ...policies.rollout import EpisodeRecord
from ..configs.configuration import (
    AgentConfiguration,
    Configuration,
    ScriptedConfiguration,
    display_path,
    stiffness_levels,
)
from ..report.output import check_output
from ..report.pipeline import run_eval

DEMO_ENV = "impedance_gym/UnitMass-v1"
"""The task where learned gains do best in the campaign (issue 13; ``docs/results.md``): its 2M-step agents beat
fixed gains on two of three seeds. ``--env`` runs any other task with shipped agents."""
DEMO_EPISODES = 60
"""Episodes per seed and configuration: 180 episodes in all, 80 steps each on UnitMass-v1 (100 on PegInHole-v0,
about 45 s of rollouts in 2 processes there), so that the whole demo stays under 90 s."""
DEMO_SEEDS = (0,)
DEMO_LEVEL = "medium"


class NoShippedAgentError(LookupError):
    """No shipped agent was trained on the env asked for."""


def shipped_agents(env_id: str) -> list[str]:
    """Names of the shipped agents trained on ``env_id`` (see :func:`impedance_gym.policies.pretrained`), sorted."""
    root = pretrained_root()
    return [name for name in pretrained() if AgentSpec.read(root / name / "config.yaml").env_id == env_id]


def training_score(name: str) -> float:
    """The shipped agent's ``mean_reward`` in training's evaluation (its ``agent.json``; -inf if missing)."""
    path = pretrained_root() / name / "agent.json"
    try:
        return float(json.loads(path.read_text())["mean_reward"])
    except (OSError, KeyError, ValueError, TypeError):  # TypeError: recorded as null
        return float("-inf")


def _budget(spec: AgentSpec) -> tuple[str, int]:
    return spec.algo, int(spec.hyperparams.get("n_timesteps", 0))


def training_budget(name: str) -> tuple[str, int]:
    """(algorithm, env steps) the shipped agent was trained with (its ``config.yaml``)."""
    return _budget(AgentSpec.read(pretrained_root() / name / "config.yaml"))


def pick_agents(env_id: str) -> dict[str, str]:
    """gains family -> shipped agent: ``"learned"`` (any variable gains mode) and ``"fixed"``.

    The two are a campaign pair: the learned agent with the best training score among those that have a
    fixed-gain agent of the same algorithm and budget (:func:`training_budget`), and the best-scored
    fixed-gain agent of that budget. Without such a pair, each family's best-scored agent, where shipped.

    Raises:
        NoShippedAgentError: no shipped agent for ``env_id`` (the message lists the shipped ones).
    """
    agents = shipped_agents(env_id)
    if not agents:
        raise NoShippedAgentError(f"no shipped agent was trained on {env_id!r}; shipped: {pretrained()}")
    root = pretrained_root()
    specs = {name: AgentSpec.read(root / name / "config.yaml") for name in agents}  # one read per agent
    fixed = [name for name in agents if specs[name].gains == "fixed"]  # lists, in name order: ties go to the first
    learned = [name for name in agents if specs[name].gains != "fixed"]
    fixed_budgets = {_budget(specs[name]) for name in fixed}
    paired = [name for name in learned if _budget(specs[name]) in fixed_budgets]
    if paired:
        best = max(paired, key=training_score)
        budget_mates = [name for name in fixed if _budget(specs[name]) == _budget(specs[best])]
        return {"learned": best, "fixed": max(budget_mates, key=training_score)}
    out = {}
    if learned:
        out["learned"] = max(learned, key=training_score)
    if fixed:
        out["fixed"] = max(fixed, key=training_score)
    return out


def demo_configurations(env_id: str, level: str = DEMO_LEVEL) -> tuple[list[Configuration], dict[str, Any]]:
    """(configurations, notes with the models) of the demo (see the module docstring).

    Raises:
        NoShippedAgentError: no shipped agent for ``env_id``.
        ValueError: a bad ``level``.
    """
    root = pretrained_root()
    configs, notes = [], {"models": {}, "grid_search": {}, "picked_by": "best mean_reward in training's evaluation"}
    for _, name in pick_agents(env_id).items():
        spec = AgentSpec.read(root / name / "config.yaml")
        label = f"{name} ({spec.gains})"
        configs.append(AgentConfiguration(label, name, agent_gains=spec.gains))
        notes["models"][label] = display_path(root / name)
    env = gym.make(env_id, gains="fixed")
    try:
        value = stiffness_levels(env, [level])[level]
    finally:
        env.close()
    configs.append(ScriptedConfiguration(f"scripted K={value:g} ({level})", env_id, value, level))
    return configs, notes


def run_demo(
    env_id: str = DEMO_ENV,
    episodes: int = DEMO_EPISODES,
    seeds: tuple[int, ...] = DEMO_SEEDS,
    out: Path | str = "runs/demo",
    level: str = DEMO_LEVEL,
    reps: int = 2000,
    workers: int = 2,
    progress: bool | None = None,
    on_done: Callable[[str, list[EpisodeRecord]], None] | None = None,
    overwrite: bool = False,
    configs: tuple[list[Configuration], dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Evaluate the demo's configurations of ``env_id`` and write the report into ``out``.

    ``configs``: the result of :func:`demo_configurations` when the caller has it already.

    Returns:
        The content of ``out/results.json``.

    Raises:
        NoShippedAgentError: no shipped agent for ``env_id`` (the message lists the shipped ones).
        OutputError: ``out`` holds a run (without ``overwrite``) or is not writable.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    check_output(out, overwrite)
    configs, notes = configs if configs is not None else demo_configurations(env_id, level)
    return run_eval(
        env_id=env_id, agents=[], baseline=False, levels=[], episodes=episodes, seeds=list(seeds), out=Path(out),
        reps=reps, workers=workers, progress=progress, on_done=on_done, overwrite=overwrite, configs=configs,
        notes=notes,
    )  # fmt: skip
