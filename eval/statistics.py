"""Statistics over episodes: means with bootstrap CIs, IQM and probability of improvement (rliable), winners.

Every statistic is over the episodes of a configuration (all evaluation seeds
pooled, NaN episodes dropped; ``n`` is the number kept). Significance rule,
used everywhere here: two configurations differ significantly on a metric
when the 95 % percentile-bootstrap CIs of their means do not overlap. (This is
conservative: non-overlap implies a significant difference, not the converse.)
The probability of improvement is reported beside it, not used to decide.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from .metrics import DESCRIPTIVE, METRICS

CONFIDENCE = 0.95
DEFAULT_REPS = 2000
RLIABLE_METRICS = ("success", "return", "peak_force", "over_limit_impulse", "force_rmse", "energy")
"""Metrics that get rliable's IQM and probability of improvement (its bootstrap costs about 0.5 s per call)."""


def bootstrap_mean_ci(
    values: np.ndarray, reps: int = DEFAULT_REPS, seed: int = 0, confidence: float = CONFIDENCE
) -> tuple[float, float, float, int]:
    """(mean, CI low, CI high, n) of the finite entries: percentile bootstrap of the mean (NaNs if n = 0)."""
    values = np.asarray(values, dtype=np.float64)
    values = values[np.isfinite(values)]
    n = len(values)
    if n == 0:
        return float("nan"), float("nan"), float("nan"), 0
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, n, size=(reps, n))].mean(axis=1)
    alpha = (1 - confidence) / 2
    low, high = np.quantile(means, [alpha, 1 - alpha])
    return float(values.mean()), float(low), float(high), n


def _rliable():
    from rliable import library as rly
    from rliable import metrics as rmetrics

    return rly, rmetrics


def iqm_ci(values: np.ndarray, reps: int = DEFAULT_REPS, seed: int = 0) -> tuple[float, float, float]:
    """(IQM, CI low, CI high) of the finite entries with rliable (stratified bootstrap); NaNs if fewer than 2."""
    values = np.asarray(values, dtype=np.float64)
    values = values[np.isfinite(values)]
    if len(values) < 2:
        return float("nan"), float("nan"), float("nan")
    rly, rmetrics = _rliable()
    with warnings.catch_warnings():  # arch: "random_state is deprecated" (rliable passes a RandomState)
        warnings.simplefilter("ignore", FutureWarning)
        point, interval = rly.get_interval_estimates(
            {"x": values[:, None]},
            lambda scores: np.array([rmetrics.aggregate_iqm(scores)]),
            reps=reps,
            random_state=np.random.RandomState(seed),
        )
    return float(point["x"][0]), float(interval["x"][0, 0]), float(interval["x"][1, 0])


def probability_of_improvement(
    x: np.ndarray, y: np.ndarray, higher_is_better: bool = True, reps: int = DEFAULT_REPS, seed: int = 0
) -> tuple[float, float, float]:
    """(P(X better than Y), CI low, CI high) with rliable (Mann-Whitney, ties count 1/2); NaNs if either is empty."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    if len(x) < 2 or len(y) < 2:
        return float("nan"), float("nan"), float("nan")
    if not higher_is_better:
        x, y = -x, -y
    rly, rmetrics = _rliable()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        point, interval = rly.get_interval_estimates(
            {"xy": (x[:, None], y[:, None])},
            rmetrics.probability_of_improvement,
            reps=reps,
            random_state=np.random.RandomState(seed),
        )
    return float(point["xy"]), float(interval["xy"][0]), float(interval["xy"][1])


def ranked_metrics(table: pd.DataFrame) -> list[str]:
    """Metrics of :data:`METRICS` with a direction and at least one finite value in ``table``."""
    return [
        name
        for name in METRICS
        if name not in DESCRIPTIVE and name in table and np.isfinite(table[name].to_numpy(dtype=float)).any()
    ]


def summarize(table: pd.DataFrame, reps: int = DEFAULT_REPS) -> pd.DataFrame:
    """One row per (label, metric): n, mean, mean_low, mean_high, iqm, iqm_low, iqm_high (NaN outside
    :data:`RLIABLE_METRICS`), unit."""
    rows = []
    for label, group in table.groupby("label", sort=False):
        for name, (unit, _) in METRICS.items():
            if name not in group:
                continue
            values = group[name].to_numpy(dtype=float)
            mean, low, high, n = bootstrap_mean_ci(values, reps)
            nan3 = (float("nan"),) * 3
            iqm, iqm_low, iqm_high = iqm_ci(values, reps) if name in RLIABLE_METRICS else nan3
            rows.append(
                dict(
                    label=label, metric=name, unit=unit, n=n, mean=mean, mean_low=low, mean_high=high,
                    iqm=iqm, iqm_low=iqm_low, iqm_high=iqm_high,
                )
            )  # fmt: skip
    return pd.DataFrame(rows)


def improvement_table(table: pd.DataFrame, reference: str, reps: int = DEFAULT_REPS) -> pd.DataFrame:
    """P(reference better than each other) per ranked metric of :data:`RLIABLE_METRICS`, with its 95 % CI and sizes."""
    rows = []
    ref = table[table["label"] == reference]
    for name in ranked_metrics(table):
        if name not in RLIABLE_METRICS:
            continue
        higher = METRICS[name][1]
        for label, group in table.groupby("label", sort=False):
            if label == reference:
                continue
            p, low, high = probability_of_improvement(ref[name], group[name], higher, reps)
            rows.append(
                dict(
                    metric=name, reference=reference, other=label, probability=p, low=low, high=high,
                    n_reference=int(np.isfinite(ref[name].to_numpy(dtype=float)).sum()),
                    n_other=int(np.isfinite(group[name].to_numpy(dtype=float)).sum()),
                )
            )  # fmt: skip
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class Verdict:
    """Who wins one metric.

    Attributes:
        metric: the metric.
        best: label with the best mean.
        significant: its CI overlaps no other configuration's.
        ties: labels whose CIs overlap the best's (not significantly different).
        sentence: the plain-language statement.
    """

    metric: str
    best: str
    significant: bool
    ties: tuple[str, ...]
    sentence: str


def _fmt(value: float) -> str:
    return "nan" if not np.isfinite(value) else f"{value:.4g}"


def verdicts(summary: pd.DataFrame, gains_of: dict[str, str]) -> list[Verdict]:
    """A :class:`Verdict` per ranked metric; ``gains_of`` maps label -> "learned", "fixed" or "fixed (trained)"."""
    out = []
    for name in METRICS:
        if name in DESCRIPTIVE:
            continue
        rows = summary[(summary["metric"] == name) & (summary["n"] > 0)]
        if rows.empty:
            continue
        unit, higher = METRICS[name]
        rows = rows.sort_values("mean", ascending=not higher, kind="stable")
        best = rows.iloc[0]
        others = rows.iloc[1:]
        direction = "highest" if higher else "lowest"
        head = (
            f"**{name}** ({unit}, {'higher' if higher else 'lower'} is better): **{best['label']}** "
            f"({gains_of.get(best['label'], '?')} gains) has the {direction} mean, {_fmt(best['mean'])} "
            f"[{_fmt(best['mean_low'])}, {_fmt(best['mean_high'])}], n = {int(best['n'])}"
        )
        if others.empty:
            out.append(Verdict(name, best["label"], False, (), head + "; it is the only configuration with data."))
            continue
        if (rows["mean_high"] == rows["mean_low"]).all() and rows["mean"].nunique() == 1:
            sentence = f"**{name}** ({unit}): every configuration has the same value, {_fmt(best['mean'])}; no winner."
            out.append(Verdict(name, "", False, tuple(rows["label"]), sentence))
            continue
        if higher:
            overlap = others[others["mean_high"] >= best["mean_low"]]
        else:
            overlap = others[others["mean_low"] <= best["mean_high"]]
        ties = tuple(overlap["label"])
        if ties:
            listed = ", ".join(f"{t} ({_fmt(m)})" for t, m in zip(overlap["label"], overlap["mean"], strict=True))
            sentence = f"{head}; the difference is **not significant** against {listed} (95 % CIs overlap)."
        else:
            runner = others.iloc[0]
            sentence = (
                f"{head}; it **wins significantly** (its 95 % CI overlaps no other; next is {runner['label']}, "
                f"{_fmt(runner['mean'])} [{_fmt(runner['mean_low'])}, {_fmt(runner['mean_high'])}])."
            )
        if gains_of.get(best["label"], "").startswith("fixed") and "learned" in gains_of.values():
            sentence += " Fixed gains are best here."
        out.append(Verdict(name, best["label"], not ties, ties, sentence))
    return out


def json_safe(value: Any) -> Any:
    """``value`` with NaN and infinity as None and numpy scalars as Python ones, recursively (for strict JSON)."""
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, np.generic):
        return json_safe(value.item())
    return value
