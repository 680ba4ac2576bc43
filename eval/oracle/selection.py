"""Selection: scoring candidates on the selection episodes, and choosing the best fixed gains and the best trial.

Selection score: the objective metrics (the task card's :class:`~impedance_gym.envs.task_card.OracleCard`: success
on every task; ``objective`` may name others, e.g. success then peak force), each in its better direction,
compared lexicographically, then the mean return to break ties.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from ...envs.task_card import OracleCard
from ...policies.schedules import ScheduleParams
from ..configs.candidates import Candidate, fixed_candidate
from ..stats.metrics import METRICS, episode_metrics
from .grid import Grid
from .runner import Runner
from .settings import OracleSettings


def finite_mean(values: Sequence[float]) -> float:
    """Mean of the finite entries (NaN if none)."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return float(values.mean()) if values.size else float("nan")


def selection_score(rows: Sequence[Mapping[str, float]], objectives: Sequence[str]) -> tuple[float, ...]:
    """(each objective's mean in its better direction (negated if lower is better), ..., mean return): compared
    lexicographically, larger wins. NaN episodes of a metric are dropped (time to success counts successes
    only); none left gives -inf."""
    out = []
    for objective in objectives:
        values = np.array([r[objective] for r in rows], dtype=float)
        finite = values[np.isfinite(values)]
        out.append(METRICS[objective].key(float(finite.mean())) if finite.size else -math.inf)
    return (*out, float(np.mean([r["return"] for r in rows])))


def choose_fixed(
    runner: Runner, grid: Grid, settings: OracleSettings, task: OracleCard, objective: Sequence[str]
) -> tuple[pd.DataFrame, Candidate, tuple[float, ...]]:
    """Every grid point on the selection episodes; the best by the selection score wins.

    Returns:
        (the grid table: one row per point with its score, headline means and gains; the winner, labelled
        ``best fixed (<point>)``; its selection score).
    """
    env = runner.env
    full = env.unwrapped.layout.mode == "variable_full"
    select_seed = settings.seeds[1]
    grid_rows, grid_candidates = [], []
    for point in grid.points():
        candidate = fixed_candidate(env, point)
        records = runner.run(candidate, select_seed, settings.select_episodes, "grid")
        rows = [episode_metrics(r) for r in records]
        score = selection_score(rows, objective)
        grid_candidates.append(candidate)
        grid_rows.append(
            {
                "label": candidate.label,
                "score": score,
                **{f"mean {m}": finite_mean([r[m] for r in rows]) for m in dict.fromkeys(task.headline)},
                "mean return": score[-1],
                **{f"K[{i}]": v for i, v in enumerate(candidate.fixed["K"])},
                "zeta[0]": candidate.fixed["damping_ratio"][0],
                **({"M[0]": candidate.fixed["M"][0]} if full else {}),
            }
        )
    best = max(range(len(grid_rows)), key=lambda i: grid_rows[i]["score"])
    winner = dataclasses.replace(grid_candidates[best], label=f"best fixed ({grid_candidates[best].label[6:]})")
    return pd.DataFrame(grid_rows), winner, grid_rows[best]["score"]


def selection_of(
    runner: Runner, candidate: Candidate, settings: OracleSettings, objective: Sequence[str]
) -> tuple[float, ...]:
    """``candidate``'s selection score over the selection episodes (counted as ``"selection"``)."""
    records = runner.run(candidate, settings.seeds[1], settings.select_episodes, "selection")
    return selection_score([episode_metrics(r) for r in records], objective)


def choose_trial(
    runner: Runner,
    search_table: pd.DataFrame,
    schedules: Sequence[ScheduleParams],
    settings: OracleSettings,
    objective: Sequence[str],
) -> tuple[Candidate, tuple[float, ...]]:
    """The ``top_k`` CMA-ES trials by search score re-run on the selection episodes; the best by the selection
    score wins. Each re-run trial's score is written into ``search_table["selection_score"]`` (None for the rest).

    Returns:
        (the winner, labelled ``optimised schedule (trial <n>)``; its selection score).
    """
    search_table["selection_score"] = None
    order = np.argsort(-search_table["score"].to_numpy(float), kind="stable")[: settings.top_k]
    best_trial, best_trial_score = None, (-math.inf,) * (len(objective) + 1)
    for index in order:
        candidate = Candidate(f"trial {int(search_table['trial'].iloc[index])}", "optimised", schedule=schedules[index])
        score = selection_of(runner, candidate, settings, objective)
        search_table.at[search_table.index[index], "selection_score"] = score
        if score > best_trial_score:
            best_trial, best_trial_score = index, score
    optimised = Candidate(
        f"optimised schedule (trial {int(search_table['trial'].iloc[best_trial])})",
        "optimised",
        schedule=schedules[best_trial],
    )
    return optimised, best_trial_score


def choose_top(
    runner: Runner,
    search_table: pd.DataFrame,
    candidates: Sequence[Candidate],
    settings: OracleSettings,
    objective: Sequence[str],
    label: str,
    purpose: str = "selection_traj",
) -> tuple[Candidate, tuple[float, ...]]:
    """:func:`choose_trial` for any searched candidates (the force-aware lines): the ``top_k`` trials by search
    score re-run on the selection episodes (counted as ``purpose``), the best by the selection score wins; each
    re-run trial's score goes into ``search_table["selection_score"]``.

    Returns:
        (the winner, labelled ``<label> (trial <n>)``; its selection score).
    """
    search_table["selection_score"] = None
    order = np.argsort(-search_table["score"].to_numpy(float), kind="stable")[: settings.top_k]
    best, best_score = None, (-math.inf,) * (len(objective) + 1)
    for index in order:
        records = runner.run(candidates[index], settings.seeds[1], settings.select_episodes, purpose)
        score = selection_score([episode_metrics(r) for r in records], objective)
        search_table.at[search_table.index[index], "selection_score"] = score
        if best is None or score > best_score:
            best, best_score = index, score
    trial = int(search_table["trial"].iloc[best])
    return dataclasses.replace(candidates[best], label=f"{label} (trial {trial})"), best_score
