"""``impedance-gym oracle``: can the best gain schedule beat the best fixed gains on a task's scripted trajectory?

Issue #12: before any RL, a contact task must be able to reward varying the
gains. For one task this runs the task's scripted baseline
(:func:`~impedance_gym.policies.scripted_policy`) with its trajectory unchanged,
in a variable gains mode, with three kinds of gains, on the same seeded
episodes:

1. **best fixed**: a grid over per-axis-group K* (and zeta, and M* in
   ``variable_full``), held by :class:`~impedance_gym.policies.FixedGainsPolicy`;
   the grid point with the best selection score on the *selection* episodes wins.
2. **hand schedule**: the task's :data:`~impedance_gym.policies.schedules.HAND_SCHEDULES` entry.
3. **optimised schedule**: :class:`~impedance_gym.policies.schedules.PhaseSchedule`
   parameters (per phase: log K* per axis group, one zeta, log M* per group in
   ``variable_full``; a contact force loop's gain and target force) searched by
   optuna's CMA-ES sampler, warm-started at the hand schedule. Each trial runs
   ``search_episodes`` *search* episodes and scores their mean return; the
   search stops once it has spent ``search_budget`` env steps. The ``top_k``
   trials are then re-run on the selection episodes and the best by the
   selection score wins.

The best schedule is the better of 2 and 3 on the selection episodes. All
three are then run on the *evaluation* episodes (n = ``episodes``), which no
choice has seen. Every episode runs through the one rollout loop
(:func:`~impedance_gym.policies.rollout`): episode i of seed s is reset with
:func:`~impedance_gym.policies.episode_seed` ``(s, i)`` = ``SEED_STRIDE * s + i``;
the evaluation, selection and search seeds differ.

Selection score: the objective metrics (the task card's
:class:`~impedance_gym.envs.task_card.OracleCard`: success on every task; ``objective`` may name
others, e.g. success then peak force), each in its better direction, compared lexicographically,
then the mean return to break ties.

Gap rule (per headline metric): the paired difference ``schedule - fixed``
over the evaluation episodes (both finite), with a 95 % percentile-bootstrap
CI. A **gap** is an improvement of at least :data:`GAP_THRESHOLD` (20 %)
relative to the best fixed gains' mean, in the metric's better direction,
with the CI of the paired difference excluding 0 on that side. With a fixed
mean of 0 any significant improvement counts as a gap.

A run directory holds the same files as ``impedance-gym eval`` where they
apply: ``metrics.csv`` (one row per evaluation episode and configuration),
``summary.csv`` (:func:`~impedance_gym.eval.statistics.summarize`),
``results.json``, ``bars.png``, ``report.md``/``report.html``; and the
oracle's own ``gaps.csv`` (the paired differences and verdicts),
``grid.csv``, ``search.csv`` (every CMA-ES trial) and ``gains_vs_force.png``
(the schedules' K* against the observed contact force over one episode).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd

from ..control.exceptions import ImpedanceGymError
from ..envs.task_card import OracleCard, task_cards
from ..policies import FixedGainsPolicy, scripted_policy
from ..policies.rollout import SEED_STRIDE, EpisodeRecord, rollout
from ..policies.schedules import (
    PhaseGains,
    PhaseSchedule,
    ScheduledPolicy,
    ScheduleParams,
    axis_groups,
    hand_schedule,
)
from . import plots
from .metrics import METRICS, episode_metrics, ranked
from .render import render
from .report import write_probe
from .statistics import DEFAULT_REPS, bootstrap_mean_ci, json_safe, summarize

GAP_THRESHOLD = 0.2
"""Smallest relative improvement of the best schedule over the best fixed gains that counts as a gap."""


class OracleError(ImpedanceGymError, ValueError):
    """Bad oracle input (the message says which)."""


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
class Grid:
    """The fixed-gain grid: values per axis group (each (group, value) product is one candidate).

    Attributes:
        K: group -> K* values (N/m; N·m/rad for rotation).
        damping_ratio: zeta values, applied to every axis.
        M: group -> M* values (kg), only in ``variable_full`` (empty: the env's fixed M*).
    """

    K: Mapping[str, tuple[float, ...]]
    damping_ratio: tuple[float, ...] = (1.0,)
    M: Mapping[str, tuple[float, ...]] = dataclasses.field(default_factory=dict)

    def points(self) -> list[dict[str, dict[str, float]]]:
        """Every grid point as ``{"K": {group: value}, "damping_ratio": {"all": value}, "M": {group: value}}``."""
        k_groups, m_groups = list(self.K), list(self.M)
        out = []
        for ks in itertools.product(*(self.K[g] for g in k_groups)):
            for zeta in self.damping_ratio:
                for ms in itertools.product(*(self.M[g] for g in m_groups)):
                    out.append(
                        {
                            "K": dict(zip(k_groups, ks, strict=True)),
                            "damping_ratio": {"all": zeta},
                            "M": dict(zip(m_groups, ms, strict=True)),
                        }
                    )
        return out

    def size(self) -> int:
        return len(self.points())


class GridError(OracleError):
    """A grid override that cannot be read or does not fit the env (unknown group, non-positive value)."""


def parse_group_values(spec: str) -> tuple[str, tuple[float, ...]]:
    """``"vertical=100,300,1000"`` -> ``("vertical", (100.0, 300.0, 1000.0))``.

    Raises:
        GridError: ``"grid entry must be GROUP=V1,V2,... with positive numbers, got 'x'"``.
    """
    group, sep, values = spec.partition("=")
    try:
        numbers = tuple(float(v) for v in values.split(","))
    except ValueError:
        numbers = ()
    if not sep or not group or not numbers or not all(np.isfinite(v) and v > 0 for v in numbers):
        raise GridError(f"grid entry must be GROUP=V1,V2,... with positive numbers, got {spec!r}")
    return group, numbers


@dataclasses.dataclass(frozen=True)
class GridOverride:
    """Grid values given by the user, laid over :func:`default_grid` at run time (a group or the zeta values left
    out keep the default grid's).

    Attributes:
        K: group -> K* values (N/m; N·m/rad for rotation).
        damping_ratio: zeta values (None: the default grid's).
        M: group -> M* values (kg), ``variable_full`` only.
    """

    K: Mapping[str, tuple[float, ...]] = dataclasses.field(default_factory=dict)
    damping_ratio: tuple[float, ...] | None = None
    M: Mapping[str, tuple[float, ...]] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        for key in ("K", "M"):
            for group, values in getattr(self, key).items():
                if not values or not all(np.isfinite(v) and v > 0 for v in values):
                    raise GridError(f"grid {key} values of {group!r} must be positive numbers, got {list(values)}")
        if self.damping_ratio is not None and (
            not self.damping_ratio or not all(np.isfinite(v) and v > 0 for v in self.damping_ratio)
        ):
            raise GridError(f"grid zeta values must be positive numbers, got {list(self.damping_ratio)}")

    def over(self, base: Grid, groups: Sequence[str]) -> Grid:
        """``base`` with these values in place of its own.

        Raises:
            GridError: a group not in ``groups``, or M* values outside ``variable_full`` (``base.M`` empty).
        """
        for key in ("K", "M"):
            for group in getattr(self, key):
                if group not in groups:
                    raise GridError(f"grid {key} group {group!r} is not one of {list(groups)}")
        if self.M and not base.M:
            raise GridError("grid M* values need gains='variable_full'")
        return Grid(
            K={**base.K, **self.K},
            damping_ratio=base.damping_ratio if self.damping_ratio is None else tuple(self.damping_ratio),
            M={**base.M, **self.M},
        )


def default_grid(env: gym.Env) -> Grid:
    """The grid used when none is given: 10 K* values log-spaced over the bounds (plus the default 300) and
    four zeta for UnitMass; 3 x 3 lateral and vertical K* at the default rotational K* for an arm (plus M* for
    ``variable_full``). The env's default fixed gains are always a grid point."""
    layout = env.unwrapped.layout
    full = layout.mode == "variable_full"
    if layout.gain_dim == 1:
        low, high = layout.bounds.K[0][0], layout.bounds.K[1][0]
        ks = tuple(sorted({*np.round(np.geomspace(low, high, 10), 1).tolist(), float(layout.fixed.K[0])}))
        return Grid(K={"axis": ks}, damping_ratio=(0.5, 1.0, 1.5, 2.0), M={"axis": (0.1, 1.0, 10.0)} if full else {})
    fixed = layout.fixed.K
    return Grid(
        K={
            "lateral": (150.0, float(fixed[0]), 1500.0),
            "vertical": (150.0, float(fixed[2]), 1500.0),
            "rotation": (float(fixed[3]),),
        },
        damping_ratio=(float(layout.fixed.damping_ratio[0]),),
        M={"lateral": (1.0, 5.0), "vertical": (1.0, 5.0)} if full else {},
    )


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


# -- candidates -----------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Candidate:
    """A way of setting the gains on the scripted trajectory.

    Attributes:
        label: its name in tables.
        kind: ``"fixed"``, ``"hand"`` or ``"optimised"``.
        fixed: per-axis constants ``{"K", "damping_ratio", "M"}`` (lists, physical units) for ``"fixed"``.
        schedule: the schedule otherwise.
    """

    label: str
    kind: str
    fixed: Mapping[str, tuple[float, ...]] | None = None
    schedule: ScheduleParams | None = None

    @classmethod
    def from_description(cls, data: Mapping[str, Any]) -> Candidate:
        """The inverse of :meth:`describe` (an entry of ``results.json["configurations"]``)."""
        if "fixed" in data:
            fixed = {key: tuple(float(v) for v in values) for key, values in data["fixed"].items()}
            return cls(data["label"], data["kind"], fixed=fixed)
        return cls(data["label"], data["kind"], schedule=ScheduleParams.from_dict(data["schedule"]))

    def describe(self) -> dict[str, Any]:
        if self.fixed is not None:
            return {"label": self.label, "kind": self.kind, "fixed": {k: list(v) for k, v in self.fixed.items()}}
        return {"label": self.label, "kind": self.kind, "schedule": self.schedule.as_dict()}


def fixed_candidate(env: gym.Env, point: Mapping[str, Mapping[str, float]], label: str | None = None) -> Candidate:
    """A fixed-gains candidate from a grid point (group -> value; ``"all"`` for every axis); the other axes keep
    the env's fixed gains, and every value is clipped to the env's gain bounds (the action can only hold those)."""
    layout = env.unwrapped.layout
    groups = axis_groups(env)
    values = {}
    for key in ("K", "damping_ratio", "M"):
        vector = np.array(getattr(layout.fixed, key), dtype=np.float64)
        for group, value in point.get(key, {}).items():
            vector[groups[group] if group != "all" else slice(None)] = value
        low, high = getattr(layout.bounds, key)
        values[key] = tuple(np.clip(vector, low, high).tolist())
    if label is None:
        shown = [
            f"{key}_{group}={value:g}"
            for key in ("K", "damping_ratio", "M")
            for group, value in point.get(key, {}).items()
        ]
        label = "fixed " + " ".join(shown)
    return Candidate(label, "fixed", fixed=values)


def make_policy(candidate: Candidate, env: gym.Env) -> Any:
    """The policy of a candidate on ``env``: the scripted baseline with constant or scheduled gains."""
    if candidate.kind == "fixed":
        decoded = env.unwrapped.layout.variable_gains
        held = {key: np.array(candidate.fixed[key]) for key in decoded}
        return FixedGainsPolicy(scripted_policy(env), env.unwrapped.layout, **held)
    return ScheduledPolicy(env, PhaseSchedule(env, candidate.schedule))


def oracle_run(run_dir: Path | str) -> tuple[dict[str, Any], Candidate, Candidate]:
    """An oracle run's ``results.json`` and its two judged configurations: (results, best fixed, best schedule).

    Raises:
        OracleError: ``"no oracle run in 'x' (results.json missing or unreadable)"``.
    """
    path = Path(run_dir) / "results.json"
    try:
        results = json.loads(path.read_text())
        configurations = {c["label"]: Candidate.from_description(c) for c in results["configurations"]}
        best_fixed = next(c for c in configurations.values() if c.kind == "fixed")
        if "settings" not in results:  # a run without its settings is no run: raise here, not in a caller
            raise KeyError("settings")
        return results, best_fixed, configurations[results["best_schedule"]]
    except (OSError, ValueError, KeyError, StopIteration):
        raise OracleError(f"no oracle run in {str(run_dir)!r} (results.json missing or unreadable)") from None


# -- the searched schedule family -----------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class SearchSpace:
    """Unit-cube coordinates of :class:`ScheduleParams` for CMA-ES: names and their decoding.

    Per phase: ln K* of each group within its bounds, one zeta (if decoded), ln M* per group (``variable_full``);
    then the contact force loop's gain in [0, 1.5] and ln of its target in ``force_ref_range``.
    """

    groups: tuple[str, ...]
    k_bounds: Mapping[str, tuple[float, float]]
    zeta_bounds: tuple[float, float] | None
    m_bounds: Mapping[str, tuple[float, float]] | None
    force_ref_range: tuple[float, float]
    contact_threshold: float
    force_loop: tuple[tuple[str, Any], ...] = ()
    max_force_gain: float = 1.5

    @classmethod
    def for_env(cls, env: gym.Env, task: OracleCard) -> SearchSpace:
        layout = env.unwrapped.layout
        groups = axis_groups(env)
        first = {name: int(axes[0]) for name, axes in groups.items()}

        def bounds(key: str) -> dict[str, tuple[float, float]]:
            low, high = getattr(layout.bounds, key)
            return {name: (float(low[i]), float(high[i])) for name, i in first.items()}

        decoded = layout.variable_gains
        zeta = None
        if "damping_ratio" in decoded:
            low, high = layout.bounds.damping_ratio
            zeta = (float(low[0]), float(high[0]))
        return cls(
            tuple(groups),
            bounds("K"),
            zeta,
            bounds("M") if "M" in decoded else None,
            task.force_ref_range,
            task.contact_threshold,
            task.force_loop,
        )

    @property
    def names(self) -> list[str]:
        out = []
        for phase in ("free", "contact"):
            out += [f"{phase}.K.{g}" for g in self.groups]
            if self.zeta_bounds is not None:
                out.append(f"{phase}.zeta")
            if self.m_bounds is not None:
                out += [f"{phase}.M.{g}" for g in self.groups]
        return [*out, "force_gain", "force_ref"]

    @staticmethod
    def _log(u: float, low: float, high: float) -> float:
        return float(low * (high / low) ** float(np.clip(u, 0.0, 1.0)))

    @staticmethod
    def _unlog(v: float, low: float, high: float) -> float:
        return float(np.clip(math.log(v / low) / math.log(high / low), 0.0, 1.0)) if high > low else 0.5

    def decode(self, x: Mapping[str, float]) -> ScheduleParams:
        """Schedule of unit coordinates ``x`` (name -> [0, 1])."""
        phases = {}
        for phase in ("free", "contact"):
            k = {g: self._log(x[f"{phase}.K.{g}"], *self.k_bounds[g]) for g in self.groups}
            zeta = {}
            if self.zeta_bounds is not None:
                low, high = self.zeta_bounds
                value = low + (high - low) * float(np.clip(x[f"{phase}.zeta"], 0.0, 1.0))
                zeta = {g: value for g in self.groups}
            m = {g: self._log(x[f"{phase}.M.{g}"], *self.m_bounds[g]) for g in self.groups} if self.m_bounds else {}
            phases[phase] = PhaseGains(K=k, damping_ratio=zeta, M=m)
        return ScheduleParams(
            free=phases["free"],
            contact=phases["contact"],
            contact_threshold=self.contact_threshold,
            force_gain=self.max_force_gain * float(np.clip(x["force_gain"], 0.0, 1.0)),
            force_ref=self._log(x["force_ref"], *self.force_ref_range),
            **dict(self.force_loop),
        )

    def encode(self, params: ScheduleParams, fixed: Mapping[str, np.ndarray], groups: Mapping[str, np.ndarray]):
        """Unit coordinates of ``params`` (a group it leaves out takes the env's ``fixed`` gain); the inverse of
        :meth:`decode` within the space (a deadband or another contact threshold is not represented)."""
        x = {}
        for phase in ("free", "contact"):
            gains: PhaseGains = getattr(params, phase)
            for g in self.groups:
                value = gains.K.get(g, float(fixed["K"][groups[g][0]]))
                x[f"{phase}.K.{g}"] = self._unlog(value, *self.k_bounds[g])
            if self.zeta_bounds is not None:
                low, high = self.zeta_bounds
                value = float(
                    np.mean(
                        [gains.damping_ratio.get(g, float(fixed["damping_ratio"][groups[g][0]])) for g in self.groups]
                    )
                )
                x[f"{phase}.zeta"] = float(np.clip((value - low) / (high - low), 0.0, 1.0)) if high > low else 0.5
            if self.m_bounds is not None:
                for g in self.groups:
                    value = gains.M.get(g, float(fixed["M"][groups[g][0]]))
                    x[f"{phase}.M.{g}"] = self._unlog(value, *self.m_bounds[g])
        x["force_gain"] = float(np.clip(params.force_gain / self.max_force_gain, 0.0, 1.0))
        x["force_ref"] = self._unlog(params.force_ref, *self.force_ref_range)
        return x


# -- running --------------------------------------------------------------------------------------------


def _finite_mean(values: Sequence[float]) -> float:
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


class _Runner:
    """Runs candidates on one env and counts the env steps spent, per purpose."""

    def __init__(self, env: gym.Env) -> None:
        self.env = env
        self.steps: dict[str, int] = {}

    def run(self, candidate: Candidate, seed: int, episodes: int, purpose: str) -> list[EpisodeRecord]:
        """Episodes ``0 .. episodes - 1`` of ``seed`` (the rollout loop's seeding rule), counted under ``purpose``."""
        records = rollout(make_policy(candidate, self.env), self.env, [seed], episodes)
        self.steps[purpose] = self.steps.get(purpose, 0) + sum(r.steps for r in records)
        return records


def search_schedule(
    runner: _Runner, space: SearchSpace, start: ScheduleParams, settings: OracleSettings, fixed, groups
) -> tuple[pd.DataFrame, list[ScheduleParams]]:
    """CMA-ES (optuna's CmaEsSampler, warm-started at ``start``) over ``space``, maximising ``search_metric`` on
    the search episodes until ``settings.search_budget`` env steps are spent. Returns (one row per trial:
    number, score, steps, the unit coordinates; the schedules of the rows)."""
    import optuna
    from optuna.distributions import FloatDistribution

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    x0 = space.encode(start, fixed, groups)
    with warnings.catch_warnings():  # optuna 5 marks x0 / sigma0 deprecated (still supported): the warm start
        warnings.simplefilter("ignore", FutureWarning)
        sampler = optuna.samplers.CmaEsSampler(
            x0=x0, sigma0=0.25, seed=settings.sampler_seed, popsize=settings.popsize, warn_independent_sampling=False
        )
    study = optuna.create_study(direction="maximize", sampler=sampler)
    study.enqueue_trial(x0)  # the warm start itself is the first trial
    distributions = {name: FloatDistribution(0.0, 1.0) for name in space.names}
    rows, schedules = [], []
    spent = 0
    while spent < settings.search_budget:
        trial = study.ask(distributions)
        x = {name: trial.params[name] for name in space.names}
        params = space.decode(x)
        records = runner.run(
            Candidate(f"trial {trial.number}", "optimised", schedule=params),
            settings.seeds[2],
            settings.search_episodes,
            "search",
        )
        steps = sum(r.steps for r in records)
        spent += steps
        if settings.search_metric == "return":
            score = float(np.mean([r.episode_return for r in records]))
        else:
            score = selection_score([episode_metrics(r) for r in records], (settings.search_metric,))[0]
            score = score if np.isfinite(score) else -1e9  # CMA-ES needs a finite value
        study.tell(trial, score)
        rows.append({"trial": trial.number, "score": score, "steps": steps, **x})
        schedules.append(params)
    return pd.DataFrame(rows), schedules


# -- statistics of the gap -------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class GapVerdict:
    """The paired comparison of a schedule with the best fixed gains on one metric.

    Attributes:
        metric, schedule, fixed: what is compared.
        n: episodes where both values are finite (the pairs).
        fixed_mean, schedule_mean: means over those pairs.
        diff, diff_low, diff_high: mean of ``schedule - fixed`` and its 95 % bootstrap CI.
        relative: improvement in the better direction over ``|fixed_mean|`` (inf when that is 0 and it improves).
        gap: relative >= threshold and the CI excludes 0 on the better side.
        sentence: plain language.
    """

    metric: str
    schedule: str
    fixed: str
    n: int
    fixed_mean: float
    schedule_mean: float
    diff: float
    diff_low: float
    diff_high: float
    relative: float
    gap: bool
    sentence: str


def _fmt(value: float) -> str:
    if not np.isfinite(value):
        return "nan" if np.isnan(value) else ("+inf" if value > 0 else "-inf")
    return f"{value:.4g}"


def gap_verdict(
    metric: str,
    schedule_values: Sequence[float],
    fixed_values: Sequence[float],
    schedule: str = "schedule",
    fixed: str = "fixed",
    threshold: float = GAP_THRESHOLD,
    reps: int = DEFAULT_REPS,
) -> GapVerdict:
    """Gap or no gap on ``metric`` (see the module docstring) from per-episode values on the same episodes.

    Raises:
        OracleError: the two sequences differ in length, or the metric is unknown.
    """
    if metric not in METRICS:
        raise OracleError(f"unknown metric {metric!r}")
    a, b = np.asarray(schedule_values, dtype=float), np.asarray(fixed_values, dtype=float)
    if a.shape != b.shape:
        raise OracleError(f"paired values need the same episodes, got {a.shape} and {b.shape}")
    both = np.isfinite(a) & np.isfinite(b)
    a, b = a[both], b[both]
    higher = METRICS[metric].higher_is_better
    unit = METRICS[metric].unit
    if len(a) < 2:
        sentence = f"**{metric}**: fewer than 2 episodes where both are defined (n = {len(a)}): **no gap** shown."
        nan = float("nan")
        return GapVerdict(metric, schedule, fixed, len(a), nan, nan, nan, nan, nan, nan, False, sentence)
    diff, low, high, n = bootstrap_mean_ci(a - b, reps)
    fixed_mean, schedule_mean = float(b.mean()), float(a.mean())
    improvement = diff if higher else -diff
    if fixed_mean != 0:
        relative = improvement / abs(fixed_mean)
    else:
        relative = math.inf if improvement > 0 else (0.0 if improvement == 0 else -math.inf)
    excludes = low > 0 if higher else high < 0
    gap = bool(relative >= threshold - 1e-9 and excludes)  # 1e-9: exactly 20 % counts despite rounding
    direction = "higher" if higher else "lower"
    sentence = (
        f"**{metric}** ({unit}, {direction} is better): {schedule} {_fmt(schedule_mean)} vs {fixed} "
        f"{_fmt(fixed_mean)}, paired difference {_fmt(diff)} [{_fmt(low)}, {_fmt(high)}] (n = {n}), "
        f"{_fmt(100 * relative)} % relative: **{'gap' if gap else 'no gap'}**"
    )
    if not gap:
        why = []
        if not relative >= threshold - 1e-9:
            why.append(f"below {100 * threshold:g} %")
        if not excludes:
            why.append("the CI does not exclude 0 on the better side")
        sentence += f" ({'; '.join(why)})."
    else:
        sentence += "."
    return GapVerdict(
        metric,
        schedule,
        fixed,
        n,
        fixed_mean,
        schedule_mean,
        float(diff),
        float(low),
        float(high),
        float(relative),
        gap,
        sentence,
    )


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
    runner = _Runner(env)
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


# -- the whole run ---------------------------------------------------------------------------------------


def run_oracle(settings: OracleSettings, out: Path, log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Grid, hand schedule, CMA-ES search, selection, evaluation; writes the run directory ``out`` (see the module
    docstring) and returns results.json's content. ``log`` gets a progress line after each stage (None: silent).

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
    layout = env.unwrapped.layout
    groups = axis_groups(env)
    fixed_values = {key: np.asarray(getattr(layout.fixed, key)) for key in ("K", "damping_ratio", "M")}
    eval_seed, select_seed, _ = settings.seeds
    runner = _Runner(env)

    # 1. Fixed gains: the grid, scored on the selection episodes.
    grid = settings.grid or default_grid(env)
    if isinstance(grid, GridOverride):
        grid = grid.over(default_grid(env), list(groups))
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
                **{f"mean {m}": _finite_mean([r[m] for r in rows]) for m in dict.fromkeys(task.headline)},
                "mean return": score[-1],
                **{f"K[{i}]": v for i, v in enumerate(candidate.fixed["K"])},
                "zeta[0]": candidate.fixed["damping_ratio"][0],
                **({"M[0]": candidate.fixed["M"][0]} if layout.mode == "variable_full" else {}),
            }
        )
    grid_table = pd.DataFrame(grid_rows)
    best_fixed_index = max(range(len(grid_rows)), key=lambda i: grid_rows[i]["score"])
    best_fixed = dataclasses.replace(
        grid_candidates[best_fixed_index], label=f"best fixed ({grid_candidates[best_fixed_index].label[6:]})"
    )

    log(f"grid: {len(grid_rows)} points, {runner.steps['grid']} env steps; chosen {best_fixed.label}")
    # 2. The hand schedule, scored on the selection episodes too (it competes for "best schedule").
    hand_params = hand_schedule(env)
    hand = Candidate("hand schedule", "hand", schedule=hand_params)
    hand_score = selection_score(
        [episode_metrics(r) for r in runner.run(hand, select_seed, settings.select_episodes, "selection")], objective
    )

    log(f"hand schedule: selection score {hand_score}")
    # 3. CMA-ES on the search episodes; its top trials re-scored on the selection episodes.
    space = SearchSpace.for_env(env, task)
    search_table, schedules = search_schedule(runner, space, hand_params, settings, fixed_values, groups)
    search_table["selection_score"] = None
    order = np.argsort(-search_table["score"].to_numpy(float), kind="stable")[: settings.top_k]
    best_trial, best_trial_score = None, (-math.inf,) * (len(objective) + 1)
    for index in order:
        candidate = Candidate(f"trial {int(search_table['trial'].iloc[index])}", "optimised", schedule=schedules[index])
        records = runner.run(candidate, select_seed, settings.select_episodes, "selection")
        score = selection_score([episode_metrics(r) for r in records], objective)
        search_table.at[search_table.index[index], "selection_score"] = score
        if score > best_trial_score:
            best_trial, best_trial_score = index, score
    optimised = Candidate(
        f"optimised schedule (trial {int(search_table['trial'].iloc[best_trial])})",
        "optimised",
        schedule=schedules[best_trial],
    )
    best_schedule = optimised if best_trial_score > hand_score else hand

    log(f"search: {len(search_table)} trials, {runner.steps['search']} env steps; chosen {optimised.label}")
    # 4. Evaluation on episodes no choice has seen.
    candidates = [best_fixed, hand, optimised]
    table, records, found = compare_candidates(
        env, candidates, best_fixed.label, task.headline, eval_seed, settings.episodes, settings.reps
    )
    runner.steps["evaluation"] = int(table["steps"].sum())
    summary = summarize(table, settings.reps)
    headline_verdicts = [v for v in found if v.schedule == best_schedule.label]
    elapsed = time.time() - started

    table.to_csv(out / "metrics.csv", index=False)
    summary.to_csv(out / "summary.csv", index=False)
    grid_table.to_csv(out / "grid.csv", index=False)
    search_table.to_csv(out / "search.csv", index=False)
    gaps = pd.DataFrame([dataclasses.asdict(v) for v in found])
    gaps.to_csv(out / "gaps.csv", index=False)
    # One family: every configuration is the scripted trajectory, so every one gets a bar.
    family_of = {c.label: "scripted" for c in candidates}
    plots.bars_detail(summary, family_of, out / "bars.png", metrics=tuple(dict.fromkeys(("success", *task.headline))))
    gains_vs_force(records, [hand.label, optimised.label], best_fixed.label, groups, out / "gains_vs_force.png")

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
        "seeds": {"evaluation": eval_seed, "selection": select_seed, "search": settings.seeds[2]},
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
        "env_steps": dict(runner.steps),
        "search_trials": len(search_table),
        "seconds": round(elapsed, 1),
    }
    results = {
        "settings": settings_out,
        "best_schedule": best_schedule.label,
        "selection": {
            "best_fixed": list(grid_rows[best_fixed_index]["score"]),
            "hand": list(hand_score),
            "optimised": list(best_trial_score),
        },
        "configurations": [c.describe() for c in candidates],
        "summary": summary.to_dict(orient="records"),
        "gaps": [dataclasses.asdict(v) for v in found],
        "verdicts": [v.sentence for v in headline_verdicts],
        "gap": {v.metric: v.gap for v in headline_verdicts},
        "episodes": table.to_dict(orient="records"),
    }
    (out / "results.json").write_text(json.dumps(json_safe(results), indent=1, default=str))
    markdown, page = render(
        report_blocks(results, candidates, summary, found, grid_table, search_table), title="impedance-gym oracle"
    )
    (out / "report.md").write_text(markdown)
    (out / "report.html").write_text(page)
    return results


def _cell(summary: pd.DataFrame, label: str, metric: str) -> str:
    row = summary[(summary["label"] == label) & (summary["metric"] == metric)]
    if row.empty or int(row["n"].iloc[0]) == 0:
        return "-"
    r = row.iloc[0]
    return f"{r['mean']:.4g} [{r['mean_low']:.4g}, {r['mean_high']:.4g}] (n={int(r['n'])})"


def oracle_table(summary: pd.DataFrame, found: Sequence[GapVerdict], labels: Sequence[str], metrics: Sequence[str]):
    """The headline table: a row per configuration (mean [95 % CI] (n)) and per schedule a row of paired
    differences against the best fixed gains, with the relative change and the verdict."""
    rows = {label: {METRICS[m].title: _cell(summary, label, m) for m in metrics} for label in labels}
    for schedule in dict.fromkeys(v.schedule for v in found):
        row = {}
        for v in (v for v in found if v.schedule == schedule):
            row[METRICS[v.metric].title] = (
                f"{_fmt(v.diff)} [{_fmt(v.diff_low)}, {_fmt(v.diff_high)}] (n={v.n}), {_fmt(100 * v.relative)} %: "
                f"{'GAP' if v.gap else 'no gap'}"
            )
        rows[f"{schedule} - best fixed"] = row
    frame = pd.DataFrame.from_dict(rows, orient="index")
    frame.index.name = "configuration / paired difference"
    return frame


def report_blocks(results, candidates, summary, found, grid_table, search_table) -> list[tuple[str, Any]]:
    """The report's blocks (see :func:`impedance_gym.eval.report.render`)."""
    s = results["settings"]
    steps = s["env_steps"]
    labels = [c.label for c in candidates]
    blocks: list[tuple[str, Any]] = [
        ("h1", f"Oracle on {s['env_id']}"),
        (
            "p",
            f"The scripted trajectory, unchanged, in gains mode {s['gains']}, with the best fixed gains of a "
            f"{s['grid_points']}-point grid, the hand-written schedule and a CMA-ES-optimised schedule. "
            f"n = {s['episodes_per_configuration']} evaluation episodes per configuration (seed "
            f"{s['seeds']['evaluation']}: the same episodes for all; no choice saw them). Wall time "
            f"{s['seconds']} s.",
        ),
        ("h2", "Verdict (best schedule, chosen on the selection episodes: " + results["best_schedule"] + ")"),
        (
            "p",
            f"A gap is an improvement of at least {100 * s['gap_threshold']:g} % relative to the best fixed gains, "
            "with the 95 % bootstrap CI of the paired difference (same episodes) excluding 0 on the better side.",
        ),
        ("ul", results["verdicts"]),
        ("h2", "Headline table (means with 95 % bootstrap CIs; paired differences schedule - best fixed)"),
        ("table", oracle_table(summary, found, labels, s["headline"])),
        ("h2", "How each was chosen"),
        (
            "ul",
            [
                f"Best fixed: the grid point with the best selection score ({', '.join(s['objective'])}, then mean "
                f"return) over "
                f"{s['select_episodes']} selection episodes (seed {s['seeds']['selection']}): {labels[0]}. Grid: "
                f"{steps.get('grid', 0)} env steps.",
                f"Optimised: optuna CmaEsSampler (seed {s['sampler_seed']}, popsize {s['popsize'] or 'default'}), "
                f"warm-started at the hand schedule, maximising the mean {s['search_metric']} over "
                f"{s['search_episodes']} search "
                f"episodes (seed {s['seeds']['search']}) per trial; budget {s['search_budget_steps']} env steps, "
                f"spent {steps.get('search', 0)} in {s['search_trials']} trials. The top {s['top_k']} trials re-run "
                f"on the selection episodes; the best by the selection score is shown.",
                f"Selection (hand schedule and top trials): {steps.get('selection', 0)} env steps; evaluation: "
                f"{steps.get('evaluation', 0)} env steps.",
                f"Selection scores ({', '.join(s['objective'])}, return; lower-is-better metrics negated): best fixed "
                f"{results['selection']['best_fixed']}, hand "
                f"{results['selection']['hand']}, optimised {results['selection']['optimised']}.",
            ],
        ),
        ("h2", "Configurations"),
        ("ul", [json.dumps(json_safe(c.describe())) for c in candidates]),
        ("h2", "All metrics (means with 95 % bootstrap CIs)"),
        ("table", oracle_table(summary, [], labels, [m for m in METRICS if (summary["metric"] == m).any()])),
        ("h2", "Fixed-gain grid (selection episodes)"),
        ("table", grid_table.set_index("label")),
        ("h2", "Plots"),
        ("img", "bars.png"),
        ("img", "gains_vs_force.png"),
    ]
    best = search_table.sort_values("score", ascending=False).head(10)
    blocks += [("h2", "CMA-ES trials (best 10 by search score; all in search.csv)"), ("table", best.set_index("trial"))]
    return blocks


def gains_vs_force(
    records: Mapping[str, Sequence[EpisodeRecord]],
    schedules: Sequence[str],
    fixed: str,
    groups: Mapping[str, np.ndarray],
    path: Path,
) -> Path:
    """K* of each axis group against the contact force, first evaluation episode: over time (top, one panel per
    schedule, the best fixed K* dashed) and K* against force at every step of every evaluation episode (bottom)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(schedules), figsize=(6.5 * len(schedules), 8), squeeze=False)
    fixed_record = records[fixed][0]
    for column, label in enumerate(schedules):
        record = records[label][0]
        top, bottom = axes[0, column], axes[1, column]
        t = np.arange(1, record.steps + 1) * record.dt
        twin = top.twinx()
        twin.plot(t, record.force, color="k", lw=1.0, alpha=0.6, label="contact force")
        twin.set_ylabel("contact force, N")
        for i, (group, axes_of) in enumerate(groups.items()):
            axis = int(axes_of[0])
            top.plot(t, record.stiffness[:, axis], color=f"C{i}", label=f"K* {group} (schedule)")
            top.axhline(fixed_record.stiffness[0, axis], color=f"C{i}", ls="--", lw=0.8, label=f"K* {group} (fixed)")
            force = np.concatenate([r.force for r in records[label]])
            stiffness = np.concatenate([r.stiffness[:, axis] for r in records[label]])
            bottom.scatter(force, stiffness, s=4, alpha=0.3, color=f"C{i}", label=f"K* {group}")
        top.set_yscale("log")
        top.set_xlabel("time, s")
        top.set_ylabel("K*, N/m (N·m/rad)")
        top.set_title(f"{label}: first evaluation episode")
        top.legend(fontsize=7, loc="upper left")
        bottom.set_xscale("symlog", linthresh=1.0)
        bottom.set_yscale("log")
        bottom.set_xlabel("contact force (true, per policy step), N")
        bottom.set_ylabel("K*, N/m (N·m/rad)")
        bottom.set_title("every step of every evaluation episode")
        bottom.legend(fontsize=7, markerscale=3)
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def smoke_settings(env_id: str, **overrides: Any) -> OracleSettings:
    """A small setting for tests and a first look (5 evaluation, 4 selection, 2 search episodes, the default grid,
    a 600-step search budget, 200 bootstrap resamples): not for figures."""
    kwargs = dict(episodes=5, select_episodes=4, search_episodes=2, search_budget=600, top_k=2, reps=200)
    kwargs.update(overrides)
    return OracleSettings(env_id, **kwargs)


__all__ = [
    "GAP_THRESHOLD",
    "Candidate",
    "GapVerdict",
    "Grid",
    "GridError",
    "GridOverride",
    "OracleError",
    "OracleSettings",
    "OutputDirError",
    "SearchSpace",
    "UnknownTaskError",
    "compare_candidates",
    "default_grid",
    "fixed_candidate",
    "gap_verdict",
    "make_policy",
    "oracle_run",
    "oracle_task",
    "oracle_tasks",
    "parse_group_values",
    "run_oracle",
    "smoke_settings",
]
