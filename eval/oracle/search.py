"""The searched schedule family: unit-cube coordinates of a schedule, and the CMA-ES search over them."""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd

from ...envs.task_card import OracleCard
from ...policies.force_aware import force_aware_class, search_space, trajectory_defaults
from ...policies.schedules import PhaseGains, ScheduleParams, axis_groups
from ..configs.candidates import Candidate, fixed_candidate
from ..stats.metrics import episode_metrics
from .runner import Runner
from .selection import selection_score
from .settings import OracleSettings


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


def search_schedule(
    runner: Runner, space: SearchSpace, start: ScheduleParams, settings: OracleSettings, fixed, groups
) -> tuple[pd.DataFrame, list[ScheduleParams]]:
    """CMA-ES (optuna's CmaEsSampler, warm-started at ``start``) over ``space``, maximising ``search_metric`` on
    the search episodes until ``settings.search_budget`` env steps are spent. Returns (one row per trial:
    number, score, steps, the unit coordinates; the schedules of the rows)."""

    def build(x: Mapping[str, float], number: int) -> Candidate:
        return Candidate(f"trial {number}", "optimised", schedule=space.decode(x))

    table, candidates = cma_search(runner, space.names, space.encode(start, fixed, groups), build, settings)
    return table, [c.schedule for c in candidates]


def cma_search(
    runner: Runner,
    names: list[str],
    x0: Mapping[str, float],
    build: Callable[[Mapping[str, float], int], Candidate],
    settings: OracleSettings,
    purpose: str = "search",
) -> tuple[pd.DataFrame, list[Candidate]]:
    """CMA-ES (optuna's CmaEsSampler, warm-started at ``x0``, its first trial) over the unit cube of ``names``,
    maximising ``search_metric`` on the search episodes until ``settings.search_budget`` env steps are spent;
    ``build(x, trial number)`` is the candidate of unit coordinates ``x``. Steps are counted under ``purpose``.
    Returns (one row per trial: number, score, steps, the unit coordinates; the candidates of the rows)."""
    import optuna
    from optuna.distributions import FloatDistribution

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    with warnings.catch_warnings():  # optuna 5 marks x0 / sigma0 deprecated (still supported): the warm start
        warnings.simplefilter("ignore", FutureWarning)
        sampler = optuna.samplers.CmaEsSampler(
            x0=dict(x0), sigma0=0.25, seed=settings.sampler_seed, popsize=settings.popsize,
            warn_independent_sampling=False,
        )  # fmt: skip
    study = optuna.create_study(direction="maximize", sampler=sampler)
    study.enqueue_trial(dict(x0))  # the warm start itself is the first trial
    distributions = {name: FloatDistribution(0.0, 1.0) for name in names}
    rows, candidates = [], []
    spent = 0
    while spent < settings.search_budget:
        trial = study.ask(distributions)
        x = {name: trial.params[name] for name in names}
        candidate = build(x, trial.number)
        records = runner.run(candidate, settings.seeds[2], settings.search_episodes, purpose)
        steps = sum(r.steps for r in records)
        spent += steps
        if settings.search_metric == "return":
            score = float(np.mean([r.episode_return for r in records]))
        else:
            score = selection_score([episode_metrics(r) for r in records], (settings.search_metric,))[0]
            score = score if np.isfinite(score) else -1e9  # CMA-ES needs a finite value
        study.tell(trial, score)
        rows.append({"trial": trial.number, "score": score, "steps": steps, **x})
        candidates.append(candidate)
    return pd.DataFrame(rows), candidates


# -- the force-aware trajectory line (issue 27) ---------------------------------------------------------------------
def _to_unit(value: float, low: float, high: float, scale: str) -> float:
    if scale == "log":
        return float(np.clip(math.log(value / low) / math.log(high / low), 0.0, 1.0))
    return float(np.clip((value - low) / (high - low), 0.0, 1.0))


def _from_unit(u: float, low: float, high: float, scale: str) -> float:
    u = float(np.clip(u, 0.0, 1.0))
    return float(low * (high / low) ** u) if scale == "log" else float(low + (high - low) * u)


@dataclasses.dataclass(frozen=True)
class TrajectorySpace:
    """Unit-cube coordinates ``traj.<param>`` of a force-aware family's searched params (its ``SEARCH_SPACE``:
    linear or log within each range); params it does not search keep their defaults.

    Attributes:
        family: ``"module:Class"`` (the card's ``force_aware_trajectory``).
        space: param -> (low, high, ``"linear"`` | ``"log"``).
        defaults: the constructor's defaults (CMA-ES's start).
    """

    family: str
    space: Mapping[str, tuple[float, float, str]]
    defaults: Mapping[str, Any]

    @classmethod
    def for_env(cls, env: gym.Env) -> TrajectorySpace:
        """The card's family of ``env`` (raises ForceAwareError if it has none or it is malformed)."""
        family = force_aware_class(env)
        return cls(f"{family.__module__}:{family.__qualname__}", search_space(family), trajectory_defaults(family))

    @property
    def names(self) -> list[str]:
        return [f"traj.{name}" for name in self.space]

    def decode(self, x: Mapping[str, float]) -> dict[str, float]:
        return {name: _from_unit(x[f"traj.{name}"], *bounds) for name, bounds in self.space.items()}

    def encode(self, params: Mapping[str, Any] | None = None) -> dict[str, float]:
        """Unit coordinates of ``params`` (a param left out: its default)."""
        values = {**self.defaults, **(params or {})}
        return {f"traj.{name}": _to_unit(float(values[name]), *bounds) for name, bounds in self.space.items()}


@dataclasses.dataclass(frozen=True)
class FixedSpace:
    """Unit-cube coordinates of constant gains: ``fixed.K.<group>`` (ln K* within the bounds), ``fixed.zeta`` (if
    the mode decodes it) and ``fixed.M.<group>`` (ln M*, ``variable_full``); the grid's groups, one value each."""

    groups: tuple[str, ...]
    k_bounds: Mapping[str, tuple[float, float]]
    zeta_bounds: tuple[float, float] | None
    m_bounds: Mapping[str, tuple[float, float]] | None

    @classmethod
    def for_env(cls, env: gym.Env, task: OracleCard) -> FixedSpace:
        schedule = SearchSpace.for_env(env, task)
        return cls(schedule.groups, schedule.k_bounds, schedule.zeta_bounds, schedule.m_bounds)

    @property
    def names(self) -> list[str]:
        out = [f"fixed.K.{g}" for g in self.groups]
        if self.zeta_bounds is not None:
            out.append("fixed.zeta")
        if self.m_bounds is not None:
            out += [f"fixed.M.{g}" for g in self.groups]
        return out

    def decode(self, x: Mapping[str, float]) -> dict[str, dict[str, float]]:
        """A grid point (:func:`~impedance_gym.eval.configs.candidates.fixed_candidate`'s argument)."""
        point: dict[str, dict[str, float]] = {
            "K": {g: _from_unit(x[f"fixed.K.{g}"], *self.k_bounds[g], "log") for g in self.groups}
        }
        if self.zeta_bounds is not None:
            point["damping_ratio"] = {"all": _from_unit(x["fixed.zeta"], *self.zeta_bounds, "linear")}
        if self.m_bounds is not None:
            point["M"] = {g: _from_unit(x[f"fixed.M.{g}"], *self.m_bounds[g], "log") for g in self.groups}
        return point

    def encode(self, fixed: Mapping[str, Sequence[float]], groups: Mapping[str, np.ndarray]) -> dict[str, float]:
        """Unit coordinates of a fixed candidate's per-axis gains (each group's first axis; zeta's mean)."""
        x = {f"fixed.K.{g}": _to_unit(float(fixed["K"][groups[g][0]]), *self.k_bounds[g], "log") for g in self.groups}
        if self.zeta_bounds is not None:
            zeta = float(np.mean([fixed["damping_ratio"][groups[g][0]] for g in self.groups]))
            x["fixed.zeta"] = _to_unit(zeta, *self.zeta_bounds, "linear")
        if self.m_bounds is not None:
            for g in self.groups:
                x[f"fixed.M.{g}"] = _to_unit(float(fixed["M"][groups[g][0]]), *self.m_bounds[g], "log")
        return x


def search_fixed_trajectory(
    runner: Runner, fixed_space: FixedSpace, trajectory: TrajectorySpace, start: Candidate, settings: OracleSettings,
    groups: Mapping[str, np.ndarray],
) -> tuple[pd.DataFrame, list[Candidate]]:  # fmt: skip
    """CMA-ES over constant gains and the force-aware trajectory's params jointly, started at ``start`` (the best
    grid point) and the family's defaults, with the schedule search's budget (counted as ``"search_fixed_traj"``).
    Returns (one row per trial; the candidates, kind ``"fixed_traj"``)."""
    env = runner.env

    def build(x: Mapping[str, float], number: int) -> Candidate:
        point = fixed_space.decode(x)
        fixed = fixed_candidate(env, point).fixed
        return Candidate(f"trial {number}", "fixed_traj", fixed=fixed, trajectory=trajectory.decode(x))

    x0 = {**fixed_space.encode(start.fixed, groups), **trajectory.encode()}
    return cma_search(runner, [*fixed_space.names, *trajectory.names], x0, build, settings, "search_fixed_traj")


def search_schedule_trajectory(
    runner: Runner, space: SearchSpace, trajectory: TrajectorySpace, start: ScheduleParams, settings: OracleSettings,
    fixed: Mapping[str, np.ndarray], groups: Mapping[str, np.ndarray],
) -> tuple[pd.DataFrame, list[Candidate]]:  # fmt: skip
    """CMA-ES over the schedule family and the force-aware trajectory's params jointly, started at ``start`` (the
    best scripted schedule) and the family's defaults, with the same budget (counted as ``"search_schedule_traj"``).
    Returns (one row per trial; the candidates, kind ``"optimised_traj"``)."""

    def build(x: Mapping[str, float], number: int) -> Candidate:
        return Candidate(f"trial {number}", "optimised_traj", schedule=space.decode(x), trajectory=trajectory.decode(x))

    x0 = {**space.encode(start, fixed, groups), **trajectory.encode()}
    return cma_search(runner, [*space.names, *trajectory.names], x0, build, settings, "search_schedule_traj")
