"""One oracle run's settings, checked when they are built, and the errors of bad input."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from ...envs.task_card import OracleCard, task_cards
from ...policies.rollout import SEED_STRIDE
from ..errors import OracleError
from ..report.output import write_probe
from ..stats.metrics import ranked
from ..stats.statistics import DEFAULT_REPS
from .grid import Grid, GridOverride


class UnknownTaskError(OracleError):
    """The env id is not one of the oracle's contact tasks."""


def oracle_tasks() -> dict[str, OracleCard]:
    """Env id -> its card's :class:`~impedance_gym.envs.task_card.OracleCard`, for every task that has one."""
    return {card.id: card.oracle for card in task_cards() if card.oracle is not None}


def oracle_task(env_id: str) -> OracleCard:
    """``env_id``'s :class:`~impedance_gym.envs.task_card.OracleCard`.

    Raises:
        UnknownTaskError: ``"unknown contact task 'x'; the oracle runs on [...]"``.
    """
    tasks = oracle_tasks()
    if env_id not in tasks:
        raise UnknownTaskError(f"unknown contact task {env_id!r}; the oracle runs on {sorted(tasks)}")
    return tasks[env_id]


class OutputDirError(OracleError):
    """The output directory cannot be created or written."""


@dataclasses.dataclass(frozen=True)
class OracleSettings:
    """One oracle run.

    Attributes:
        env_id: a task whose card has an ``oracle``.
        gains: the variable gains mode every configuration runs in.
        episodes: evaluation episodes per configuration (the final figures).
        select_episodes: selection episodes per candidate (grid points, hand schedule, top CMA-ES trials).
        search_episodes: search episodes per CMA-ES trial.
        search_metric: what CMA-ES maximises per trial: ``"return"`` (the mean return) or a ranked metric's mean in
            its better direction (e.g. ``"peak_force"``, minimised).
        search_budget: env steps the CMA-ES search may spend (it stops at the first trial past it).
        top_k: CMA-ES trials re-run on the selection episodes.
        grid: the fixed-gain grid (None: :func:`default_grid`; a :class:`GridOverride`: laid over it).
        objective: the selection metrics, compared in order (None: the task's, i.e. success).
        env_kwargs: further ``gym.make`` keyword arguments, as (key, value) pairs.
        seeds: (evaluation, selection, search) seeds.
        sampler_seed: CMA-ES sampler seed.
        popsize: CMA-ES population (None: cmaes' default, 4 + 3 ln n).
        reps: bootstrap resamples.
        force_aware: run the force-aware trajectory lines (issue 27) when the task's card names a family
            (``force_aware_trajectory``); False skips them (the three scripted lines only).
    """

    env_id: str
    gains: str = "variable_kd"
    episodes: int = 50
    select_episodes: int = 20
    search_episodes: int = 10
    search_metric: str = "return"
    search_budget: int = 30000
    top_k: int = 3
    grid: Grid | GridOverride | None = None
    objective: tuple[str, ...] | None = None
    env_kwargs: tuple[tuple[str, Any], ...] = ()
    seeds: tuple[int, int, int] = (0, 1, 2)
    sampler_seed: int = 0
    popsize: int | None = None
    reps: int = DEFAULT_REPS
    force_aware: bool = True

    def __post_init__(self) -> None:
        check_env_id(self.env_id)
        for name in ("episodes", "select_episodes", "search_episodes", "top_k"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= SEED_STRIDE:
                raise OracleError(f"{name} must be an integer in [1, {SEED_STRIDE}], got {value!r}")
        if isinstance(self.search_budget, bool) or not isinstance(self.search_budget, int) or self.search_budget < 0:
            raise OracleError(f"search_budget must be a non-negative number of env steps, got {self.search_budget!r}")
        if self.gains not in ("variable_k", "variable_kd", "variable_full"):
            raise OracleError(f"gains must be variable_k, variable_kd or variable_full, got {self.gains!r}")
        if not isinstance(self.force_aware, bool):
            raise OracleError(f"force_aware must be True or False, got {self.force_aware!r}")
        if len(set(self.seeds)) != 3:
            raise OracleError(f"evaluation, selection and search seeds must differ, got {list(self.seeds)}")
        if isinstance(self.objective, str):
            object.__setattr__(self, "objective", (self.objective,))
        if self.objective is not None:
            object.__setattr__(self, "objective", tuple(self.objective))
            if not self.objective:
                raise OracleError("objective must name at least one metric")
        for objective in self.objectives:
            self._check_objective(objective)
        self._check_objective(self.search_metric, "search_metric")
        if isinstance(self.grid, GridOverride):  # checked here so that nothing runs or is written on a bad group
            groups = oracle_task(self.env_id).gain_groups
            full = Grid(K={}, M={"any": (1.0,)} if self.gains == "variable_full" else {})
            self.grid.over(full, groups)

    @property
    def objectives(self) -> tuple[str, ...]:
        """The selection metrics, in order."""
        return self.objective or (oracle_task(self.env_id).objective,)

    @staticmethod
    def _check_objective(objective: str, name: str = "objective") -> None:
        names = [metric.name for metric in ranked()]
        if objective not in names:
            raise OracleError(f"{name} must be a ranked metric of {names}, got {objective!r}")


def check_env_id(env_id: str) -> None:
    """Raises UnknownTaskError: ``"unknown contact task 'x'; the oracle runs on [...]"``."""
    oracle_task(env_id)


def check_out_dir(out: Path) -> Path:
    """Create ``out`` and check it is writable, before anything runs.

    Raises:
        OutputDirError: ``"cannot write to output directory 'x': <reason>"``.
    """
    out = Path(out)
    reason = write_probe(out)
    if reason is not None:
        raise OutputDirError(f"cannot write to output directory {str(out)!r}: {reason}")
    return out


def smoke_settings(env_id: str, **overrides: Any) -> OracleSettings:
    """A small setting for tests and a first look (5 evaluation, 4 selection, 2 search episodes, the default grid,
    a 600-step search budget, 200 bootstrap resamples): not for figures."""
    kwargs = dict(episodes=5, select_episodes=4, search_episodes=2, search_budget=600, top_k=2, reps=200)
    kwargs.update(overrides)
    return OracleSettings(env_id, **kwargs)
