"""``impedance-gym demo``: the shipped agents of one task against fixed gains, over a few episodes, with the report.

By default it evaluates, on PegInHole-v0, every shipped agent trained on it
(:func:`shipped_agents`), each gain-learning one also with its gains held at
the low, medium and high fixed stiffness, and the scripted baseline at the same
levels, over ``episodes`` episodes of each seed; then it writes the run
directory of :func:`impedance_gym.eval.report.run_eval` (report.md,
report.html, metrics, plots). Nothing is trained and nothing is downloaded.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..policies import AgentSpec, pretrained
from ..policies.artifacts import pretrained_root

DEMO_ENV = "impedance_gym/PegInHole-v0"
DEMO_LEVELS = ("low", "medium", "high")


class NoShippedAgentError(LookupError):
    """No shipped agent was trained on the env asked for."""


def shipped_agents(env_id: str) -> list[str]:
    """Names of the shipped agents trained on ``env_id`` (see :func:`impedance_gym.policies.pretrained`), sorted."""
    root = pretrained_root()
    return [name for name in pretrained() if AgentSpec.read(root / name / "config.yaml").env_id == env_id]


def run_demo(
    env_id: str = DEMO_ENV,
    episodes: int = 4,
    seeds: tuple[int, ...] = (0,),
    out: Path | str = "runs/demo",
    levels: tuple[str, ...] = DEMO_LEVELS,
    reps: int = 1000,
) -> dict[str, Any]:
    """Evaluate the shipped agents of ``env_id`` against fixed gains and write the report into ``out``.

    Returns:
        The content of ``out/results.json``.

    Raises:
        NoShippedAgentError: no shipped agent for ``env_id`` (the message lists the shipped ones).
    """
    from .report import run_eval

    agents = shipped_agents(env_id)
    if not agents:
        raise NoShippedAgentError(f"no shipped agent was trained on {env_id!r}; shipped: {pretrained()}")
    return run_eval(
        env_id=env_id,
        agents=agents,
        baseline=True,
        levels=list(levels),
        episodes=episodes,
        seeds=list(seeds),
        out=Path(out),
        reps=reps,
    )
