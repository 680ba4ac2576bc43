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
from ...policies.force_aware import has_force_aware_trajectory
from ...policies.rollout import SEED_STRIDE, EpisodeRecord
from ...policies.schedules import axis_groups, hand_schedule
from ..configs.candidates import Candidate
from ..report import plots
from ..report.render import render
from ..stats.gap import GAP_THRESHOLD, GapVerdict, fmt, gap_verdict
from ..stats.statistics import json_safe, summarize
from .grid import Grid, GridOverride, default_grid
from .plot import gains_vs_force
from .report import report_blocks
from .runner import Runner, compare_candidates
from .search import (
    FixedSpace,
    SearchSpace,
    TrajectorySpace,
    search_fixed_trajectory,
    search_schedule,
    search_schedule_trajectory,
)
from .selection import choose_fixed, choose_top, choose_trial, selection_of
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
    trajectory: TrajectoryChoice | None = None

    @property
    def candidates(self) -> list[Candidate]:
        """The evaluated candidates, the reference (best fixed) first, then the force-aware lines (if any)."""
        extra = [] if self.trajectory is None else [self.trajectory.best_fixed, self.trajectory.optimised]
        return [self.best_fixed, self.hand, self.optimised, *extra]


@dataclasses.dataclass(frozen=True)
class TrajectoryChoice:
    """What the force-aware lines (issue 27) chose, before the evaluation.

    Attributes:
        family: the card's ``force_aware_trajectory`` (``"module:Class"``).
        fixed_table, schedule_table: one row per CMA-ES trial of each joint search, with its selection score.
        best_fixed: the best constant gains with the best force-aware trajectory (kind ``"fixed_traj"``).
        optimised: the best schedule on the force-aware trajectory (kind ``"optimised_traj"``).
        best_schedule_any: the better, on the selection episodes, of the scripted best schedule and ``optimised``:
            the schedule the trajectory-proof verdict judges (against both fixed lines).
        scores: ``"best_fixed_traj"``, ``"optimised_traj"`` -> selection score.
    """

    family: str
    fixed_table: pd.DataFrame
    schedule_table: pd.DataFrame
    best_fixed: Candidate
    optimised: Candidate
    best_schedule_any: Candidate
    scores: Mapping[str, tuple[float, ...]]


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
    if settings.force_aware and has_force_aware_trajectory(env):
        trajectory = choose_trajectory(runner, choice, settings, task, objective, log)
        choice = dataclasses.replace(choice, trajectory=trajectory, scores={**choice.scores, **trajectory.scores})
    # 4. Evaluation on episodes no choice has seen.
    table, records, found = compare_candidates(
        env, choice.candidates, choice.best_fixed.label, task.headline, settings.seeds[0], settings.episodes,
        settings.reps,
    )  # fmt: skip
    traj_rows = table["kind"].isin(("fixed_traj", "optimised_traj"))  # counted apart: the scripted lines' as before
    runner.steps["evaluation"] = int(table.loc[~traj_rows, "steps"].sum())
    if traj_rows.any():
        runner.steps["evaluation_traj"] = int(table.loc[traj_rows, "steps"].sum())
    found_traj = _trajectory_gaps(choice, table, task, settings.reps)
    summary = summarize(table, settings.reps)
    elapsed = time.time() - started
    _write_tables_and_figures(out, choice, table, summary, [*found, *found_traj], records, task, axis_groups(env))
    results = _results(settings, task, objective, choice, runner.steps, elapsed, table, summary, found)
    if choice.trajectory is not None:
        results["trajectory"] = _trajectory_results(choice, found, found_traj, task)
        results["gaps"] += [dataclasses.asdict(v) for v in found_traj]
    (out / "results.json").write_text(json.dumps(json_safe(results), indent=1, default=str))
    markdown, page = render(
        report_blocks(results, choice.candidates, summary, found, choice.grid_table, choice.search_table, found_traj),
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


def choose_trajectory(
    runner: Runner, choice: Choice, settings: OracleSettings, task: OracleCard, objective: Sequence[str],
    log: Callable[[str], None],
) -> TrajectoryChoice:  # fmt: skip
    """Stage 3b (issue 27): CMA-ES over the constant gains and the force-aware trajectory's params jointly (from the
    best grid point and the family's defaults), and over the schedule family and the same trajectory params (from
    the best scripted schedule and the defaults), each with ``search_budget`` env steps; each's top trials
    re-scored on the selection episodes. ``log`` gets a line after each search."""
    env = runner.env
    layout = env.unwrapped.layout
    groups = axis_groups(env)
    fixed_values = {key: np.asarray(getattr(layout.fixed, key)) for key in ("K", "damping_ratio", "M")}
    trajectory = TrajectorySpace.for_env(env)
    fixed_table, fixed_trials = search_fixed_trajectory(
        runner, FixedSpace.for_env(env, task), trajectory, choice.best_fixed, settings, groups
    )
    best_fixed, fixed_score = choose_top(
        runner, fixed_table, fixed_trials, settings, objective, "best fixed, force-aware trajectory"
    )
    log(
        f"fixed + force-aware trajectory: {len(fixed_table)} trials, {runner.steps['search_fixed_traj']} env steps; "
        f"chosen {best_fixed.label}"
    )
    schedule_table, schedule_trials = search_schedule_trajectory(
        runner, SearchSpace.for_env(env, task), trajectory, choice.best_schedule.schedule, settings, fixed_values,
        groups,
    )  # fmt: skip
    optimised, optimised_score = choose_top(
        runner, schedule_table, schedule_trials, settings, objective, "optimised schedule, force-aware trajectory"
    )
    log(
        f"schedule + force-aware trajectory: {len(schedule_table)} trials, "
        f"{runner.steps['search_schedule_traj']} env steps; chosen {optimised.label}"
    )
    scripted_schedule = max(choice.scores["hand"], choice.scores["optimised"])
    best_schedule_any = optimised if optimised_score > scripted_schedule else choice.best_schedule
    return TrajectoryChoice(
        trajectory.family, fixed_table, schedule_table, best_fixed, optimised, best_schedule_any,
        {"best_fixed_traj": fixed_score, "optimised_traj": optimised_score},
    )  # fmt: skip


TRAJECTORY_PROOF, TRAJECTORY_GAP, NO_GAP = "trajectory-proof gap", "trajectory gap", "no gap"
"""The verdicts of the force-aware line, per headline metric (issue 27)."""


def trajectory_verdict(scripted: GapVerdict, against_fixed: Sequence[GapVerdict]) -> str:
    """``"trajectory-proof gap"`` when the best schedule (on any trajectory) beats every fixed line (the best fixed
    gains on the scripted trajectory and on the best force-aware trajectory) by the gap rule (``against_fixed``:
    one verdict per fixed line, the same metric); else ``"trajectory gap"`` when the scripted-trajectory gap
    exists (``scripted``: the best scripted schedule against the best fixed gains, both on the scripted
    trajectory); else ``"no gap"``. Judged against both fixed lines, a schedule on the force-aware trajectory
    is never credited with what the trajectory alone gives a fixed gain."""
    if against_fixed and all(v.gap for v in against_fixed):
        return TRAJECTORY_PROOF
    return TRAJECTORY_GAP if scripted.gap else NO_GAP


def _trajectory_gaps(choice: Choice, table: pd.DataFrame, task: OracleCard, reps: int) -> list[GapVerdict]:
    """The paired differences against the best fixed gains on the force-aware trajectory, from the evaluation
    table: every other configuration (the schedules, and the scripted best fixed gains)."""
    if choice.trajectory is None:
        return []
    reference = choice.trajectory.best_fixed.label
    ref = table[table["label"] == reference]
    found = []
    for label in (c.label for c in choice.candidates if c.label != reference):
        mine = table[table["label"] == label]
        for name in task.headline:
            found.append(
                gap_verdict(name, mine[name].to_numpy(float), ref[name].to_numpy(float), label, reference, reps=reps)
            )
    return found


def _pick(found: Sequence[GapVerdict], schedule: str, fixed: str, metric: str) -> GapVerdict:
    return next(v for v in found if v.schedule == schedule and v.fixed == fixed and v.metric == metric)


def _trajectory_results(
    choice: Choice, found: Sequence[GapVerdict], found_traj: Sequence[GapVerdict], task: OracleCard
) -> dict[str, Any]:
    """results.json's ``"trajectory"``: the family, the choices, and per headline metric the verdict."""
    traj = choice.trajectory
    schedule = traj.best_schedule_any.label
    verdicts, sentences = {}, []
    for metric in task.headline:
        scripted = _pick(found, choice.best_schedule.label, choice.best_fixed.label, metric)
        against = [_pick(found, schedule, choice.best_fixed.label, metric),
                   _pick(found_traj, schedule, traj.best_fixed.label, metric)]  # fmt: skip
        verdicts[metric] = trajectory_verdict(scripted, against)
        parts = [
            f"{v.fixed} {fmt(v.fixed_mean)}: {fmt(v.diff)} [{fmt(v.diff_low)}, {fmt(v.diff_high)}] (n = {v.n}), "
            f"{fmt(100 * v.relative)} %, {'gap' if v.gap else 'no gap'}"
            for v in against
        ]
        sentences.append(
            f"**{metric}**: **{verdicts[metric]}**. Scripted trajectory: {'gap' if scripted.gap else 'no gap'} "
            f"({scripted.schedule} - {scripted.fixed}: {fmt(scripted.diff)} [{fmt(scripted.diff_low)}, "
            f"{fmt(scripted.diff_high)}], {fmt(100 * scripted.relative)} %). {schedule} "
            f"({fmt(against[0].schedule_mean)}) against each fixed line: " + "; ".join(parts) + "."
        )
    return {
        "family": traj.family,
        "best_fixed": traj.best_fixed.label,
        "optimised": traj.optimised.label,
        "best_schedule_any": schedule,
        "verdict": verdicts,
        "sentences": sentences,
        "search_trials": {"fixed_traj": len(traj.fixed_table), "optimised_traj": len(traj.schedule_table)},
    }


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
    if choice.trajectory is not None:
        choice.trajectory.fixed_table.to_csv(out / "search_fixed_traj.csv", index=False)
        choice.trajectory.schedule_table.to_csv(out / "search_schedule_traj.csv", index=False)
    # One family: every configuration is a scripted trajectory (the task's, or its force-aware family), so every
    # one gets a bar.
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
