"""Running the oracle's candidates on one env: counting the env steps spent, and the judged evaluation."""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import pandas as pd

from ...policies.rollout import EpisodeRecord, rollout
from ..configs.candidates import Candidate, make_policy
from ..errors import OracleError
from ..stats.gap import GapVerdict, gap_verdict
from ..stats.metrics import episode_metrics
from ..stats.statistics import DEFAULT_REPS


class Runner:
    """Runs candidates on one env and counts the env steps spent, per purpose."""

    def __init__(self, env: gym.Env) -> None:
        self.env = env
        self.steps: dict[str, int] = {}

    def run(self, candidate: Candidate, seed: int, episodes: int, purpose: str) -> list[EpisodeRecord]:
        """Episodes ``0 .. episodes - 1`` of ``seed`` (the rollout loop's seeding rule), counted under ``purpose``."""
        records = rollout(make_policy(candidate, self.env), self.env, [seed], episodes)
        self.steps[purpose] = self.steps.get(purpose, 0) + sum(r.steps for r in records)
        return records


def compare_candidates(
    env: gym.Env,
    candidates: Sequence[Candidate],
    reference: str,
    metrics: Sequence[str],
    seed: int = 0,
    episodes: int = 50,
    reps: int = DEFAULT_REPS,
) -> tuple[pd.DataFrame, dict[str, list[EpisodeRecord]], list[GapVerdict]]:
    """Run each candidate on the same episodes of ``env`` and judge each non-reference one against ``reference``.

    Returns:
        (one row per episode and candidate: label, kind, seed, episode, steps and every metric;
        label -> records; a :class:`GapVerdict` per (candidate, metric), candidates in order).

    Raises:
        OracleError: ``reference`` is not a candidate's label, or two labels repeat.
    """
    labels = [c.label for c in candidates]
    if len(set(labels)) != len(labels):
        raise OracleError(f"two candidates share a label: {labels}")
    if reference not in labels:
        raise OracleError(f"reference {reference!r} is not one of the candidates {labels}")
    runner = Runner(env)
    rows, records = [], {}
    for candidate in candidates:
        records[candidate.label] = runner.run(candidate, seed, episodes, "evaluation")
        for record in records[candidate.label]:
            rows.append(
                {
                    "label": candidate.label,
                    "kind": candidate.kind,
                    "seed": record.seed,
                    "episode": record.episode,
                    "steps": record.steps,
                    **episode_metrics(record),
                }
            )
    table = pd.DataFrame(rows)
    found = []
    ref = table[table["label"] == reference]
    for candidate in candidates:
        if candidate.label == reference:
            continue
        mine = table[table["label"] == candidate.label]
        for name in metrics:
            found.append(
                gap_verdict(
                    name, mine[name].to_numpy(float), ref[name].to_numpy(float), candidate.label, reference, reps=reps
                )
            )
    return table, records, found
