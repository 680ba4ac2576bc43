"""The searched schedule family: unit-cube coordinates of a schedule, and the CMA-ES search over them."""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd

from ...envs.task_card import OracleCard
from ...policies.schedules import PhaseGains, ScheduleParams, axis_groups
from ..configs.candidates import Candidate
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
