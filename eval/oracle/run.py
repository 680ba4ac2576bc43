"""The whole oracle run: choose (grid, hand schedule, CMA-ES search, selection), evaluate, write the run directory.

The stages: the fixed-gain grid and the top CMA-ES trials are scored on the selection episodes
(:mod:`.selection`), the search runs on the search episodes (:mod:`.search`), and the three chosen candidates
are judged on the evaluation episodes (:func:`~.runner.compare_candidates`, the gap rule of
:mod:`impedance_gym.eval.stats.gap`); then the tables, figures (:mod:`.plot`), ``results.json`` and the report
(:mod:`.report`) are written.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd

from ...envs.task_card import OracleCard
from ...policies.rollout import SEED_STRIDE, EpisodeRecord
from ...policies.schedules import axis_groups, hand_schedule
from ..configs.candidates import Candidate
from ..report import plots
from ..report.render import render
from ..stats.gap import GAP_THRESHOLD, GapVerdict
from ..stats.statistics import json_safe, summarize
from .grid import Grid, GridOverride, default_grid
from .plot import gains_vs_force
from .report import report_blocks
from .runner import Runner, compare_candidates
from .search import SearchSpace, search_schedule
from .selection import choose_fixed, choose_trial, selection_of
from .settings import OracleSettings, check_out_dir, oracle_task


@dataclasses.dataclass(frozen=True)
class Choice:
    """What the selection chose, before the evaluation.

    Attributes:
        grid: the fixed-gain grid that ran; grid_table: one row per grid point (:func:`~.selection.choose_fixed`).
        search_table: one row per CMA-ES trial (:func:`~.search.search_schedule`), with its selection score.
        best_fixed, hand, optimised: the three candidates the evaluation judges.
        best_schedule: the better of ``hand`` and ``optimised`` on the selection episodes.
        scores: ``"best_fixed"``, ``"hand"``, ``"optimised"`` -> selection score.
    """

    grid: Grid
    grid_table: pd.DataFrame
    search_table: pd.DataFrame
    best_fixed: Candidate
    hand: Candidate
    optimised: Candidate
    best_schedule: Candidate
    scores: Mapping[str, tuple[float, ...]]

    @property
    def candidates(self) -> list[Candidate]:
        """The evaluated candidates, the reference (best fixed) first."""
        return [self.best_fixed, self.hand, self.optimised]


def run_oracle(settings: OracleSettings, out: Path, log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Grid, hand schedule, CMA-ES search, selection, evaluation; writes the run directory ``out`` (see
    :mod:`impedance_gym.eval.oracle`) and returns results.json's content. ``log`` gets a progress line after each
    stage (None: silent).

    Raises:
        UnknownTaskError, OracleError: bad settings (checked when they are built).
        OutputDirError: ``out`` cannot be written (checked before anything runs).
    """
    out = check_out_dir(out)
    started = time.time()
    task = oracle_task(settings.env_id)
    objective = settings.objectives
    env = gym.make(settings.env_id, gains=settings.gains, **dict(settings.env_kwargs))
    try:
        results = _run(env, settings, task, objective, out, started, log or (lambda message: None))
    finally:
        env.close()
    return results


def _run(
    env, settings: OracleSettings, task: OracleCard, objective: tuple[str, ...], out: Path, started: float, log
) -> dict:
    runner = Runner(env)
    choice = choose(runner, settings, task, objective, log)
    # 4. Evaluation on episodes no choice has seen.
    table, records, found = compare_candidates(
        env, choice.candidates, choice.best_fixed.label, task.headline, settings.seeds[0], settings.episodes,
        settings.reps,
    )  # fmt: skip
    runner.steps["evaluation"] = int(table["steps"].sum())
    summary = summarize(table, settings.reps)
    elapsed = time.time() - started
    _write_tables_and_figures(out, choice, table, summary, found, records, task, axis_groups(env))
    results = _results(settings, task, objective, choice, runner.steps, elapsed, table, summary, found)
    (out / "results.json").write_text(json.dumps(json_safe(results), indent=1, default=str))
    markdown, page = render(
        report_blocks(results, choice.candidates, summary, found, choice.grid_table, choice.search_table),
        title="impedance-gym oracle",
    )
    (out / "report.md").write_text(markdown)
    (out / "report.html").write_text(page)
    return results


def choose(
    runner: Runner, settings: OracleSettings, task: OracleCard, objective: Sequence[str], log: Callable[[str], None]
) -> Choice:
    """Stages 1-3 on ``runner.env``: the best fixed grid point, the hand schedule's score and the best CMA-ES trial,
    all on the selection episodes (the search on its own episodes); ``log`` gets a line after each."""
    env = runner.env
    layout = env.unwrapped.layout
    groups = axis_groups(env)
    fixed_values = {key: np.asarray(getattr(layout.fixed, key)) for key in ("K", "damping_ratio", "M")}

    # 1. Fixed gains: the grid, scored on the selection episodes.
    grid = settings.grid or default_grid(env)
    if isinstance(grid, GridOverride):
        grid = grid.over(default_grid(env), list(groups))
    grid_table, best_fixed, fixed_score = choose_fixed(runner, grid, settings, task, objective)

    log(f"grid: {len(grid_table)} points, {runner.steps['grid']} env steps; chosen {best_fixed.label}")
    # 2. The hand schedule, scored on the selection episodes too (it competes for "best schedule").
    hand_params = hand_schedule(env)
    hand = Candidate("hand schedule", "hand", schedule=hand_params)
    hand_score = selection_of(runner, hand, settings, objective)

    log(f"hand schedule: selection score {hand_score}")
    # 3. CMA-ES on the search episodes; its top trials re-scored on the selection episodes.
    space = SearchSpace.for_env(env, task)
    search_table, schedules = search_schedule(runner, space, hand_params, settings, fixed_values, groups)
    optimised, optimised_score = choose_trial(runner, search_table, schedules, settings, objective)
    best_schedule = optimised if optimised_score > hand_score else hand

    log(f"search: {len(search_table)} trials, {runner.steps['search']} env steps; chosen {optimised.label}")
    scores = {"best_fixed": fixed_score, "hand": hand_score, "optimised": optimised_score}
    return Choice(grid, grid_table, search_table, best_fixed, hand, optimised, best_schedule, scores)


def _write_tables_and_figures(
    out: Path,
    choice: Choice,
    table: pd.DataFrame,
    summary: pd.DataFrame,
    found: Sequence[GapVerdict],
    records: Mapping[str, Sequence[EpisodeRecord]],
    task: OracleCard,
    groups: Mapping[str, np.ndarray],
) -> None:
    """metrics.csv, summary.csv, grid.csv, search.csv, gaps.csv, bars.png and gains_vs_force.png."""
    table.to_csv(out / "metrics.csv", index=False)
    summary.to_csv(out / "summary.csv", index=False)
    choice.grid_table.to_csv(out / "grid.csv", index=False)
    choice.search_table.to_csv(out / "search.csv", index=False)
    gaps = pd.DataFrame([dataclasses.asdict(v) for v in found])
    gaps.to_csv(out / "gaps.csv", index=False)
    # One family: every configuration is the scripted trajectory, so every one gets a bar.
    family_of = {c.label: "scripted" for c in choice.candidates}
    plots.bars_detail(summary, family_of, out / "bars.png", metrics=tuple(dict.fromkeys(("success", *task.headline))))
    schedules = [choice.hand.label, choice.optimised.label]
    gains_vs_force(records, schedules, choice.best_fixed.label, groups, out / "gains_vs_force.png")


def _results(
    settings: OracleSettings,
    task: OracleCard,
    objective: Sequence[str],
    choice: Choice,
    steps: Mapping[str, int],
    elapsed: float,
    table: pd.DataFrame,
    summary: pd.DataFrame,
    found: Sequence[GapVerdict],
) -> dict[str, Any]:
    """results.json's content."""
    eval_seed, select_seed, search_seed = settings.seeds
    grid = choice.grid
    settings_out = {
        "env_id": settings.env_id,
        "gains": settings.gains,
        "env_kwargs": dict(settings.env_kwargs),
        "episodes_per_configuration": settings.episodes,
        "select_episodes": settings.select_episodes,
        "search_episodes": settings.search_episodes,
        "search_metric": settings.search_metric,
        "search_budget_steps": settings.search_budget,
        "top_k": settings.top_k,
        "seeds": {"evaluation": eval_seed, "selection": select_seed, "search": search_seed},
        "seed_stride": SEED_STRIDE,
        "sampler": "optuna CmaEsSampler",
        "sampler_seed": settings.sampler_seed,
        "popsize": settings.popsize,
        "objective": list(objective),
        "headline": list(task.headline),
        "gap_threshold": GAP_THRESHOLD,
        "bootstrap_reps": settings.reps,
        "grid_points": grid.size(),
        "grid": {
            "K": {g: list(v) for g, v in grid.K.items()},
            "damping_ratio": list(grid.damping_ratio),
            "M": {g: list(v) for g, v in grid.M.items()},
        },
        "env_steps": dict(steps),
        "search_trials": len(choice.search_table),
        "seconds": round(elapsed, 1),
    }
    headline_verdicts = [v for v in found if v.schedule == choice.best_schedule.label]
    return {
        "settings": settings_out,
        "best_schedule": choice.best_schedule.label,
        "selection": {name: list(score) for name, score in choice.scores.items()},
        "configurations": [c.describe() for c in choice.candidates],
        "summary": summary.to_dict(orient="records"),
        "gaps": [dataclasses.asdict(v) for v in found],
        "verdicts": [v.sentence for v in headline_verdicts],
        "gap": {v.metric: v.gap for v in headline_verdicts},
        "episodes": table.to_dict(orient="records"),
    }
