"""Statistics over episodes: means with bootstrap CIs, IQM and probability of improvement, winners.

Every statistic is over the episodes of a configuration (all evaluation seeds
pooled, NaN episodes dropped; ``n`` is the number kept). Significance rule,
used everywhere here: two configurations differ significantly on a metric
when the 95 % percentile-bootstrap CIs of their means do not overlap. (This is
conservative: non-overlap implies a significant difference, not the converse.)
The probability of improvement is reported beside it, not used to decide.

The estimators are rliable's (Agarwal et al. 2021; one task, so its stratified
bootstrap is the plain one): the IQM is the 25 % trimmed mean
(``scipy.stats.trim_mean``), the probability of improvement is the
Mann-Whitney U statistic of X over Y divided by ``m * n`` (ties count one
half), and every CI is the percentile interval of ``reps`` bootstrap
resamples. They are computed here in vectorised numpy: the resamples are one
``(reps, n)`` index array, and U comes from the rank sums of each resample,
in batches. tests/test_eval_metrics.py checks the results against rliable on
fixed data, within its bootstrap noise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy.stats import rankdata

from .metrics import METRICS

CONFIDENCE = 0.95
DEFAULT_REPS = 2000
_BATCH_ELEMENTS = 4_000_000
"""Rank resamples in batches of about this many elements (bounds the memory of probability_of_improvement)."""


def _finite(values: Any) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64).ravel()
    return values[np.isfinite(values)]


def _resample(values: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """(reps, n) bootstrap resamples of ``values`` (n,), drawn with replacement in one array operation."""
    return values[rng.integers(0, len(values), size=(reps, len(values)))]


def _interval(estimates: np.ndarray, confidence: float) -> tuple[float, float]:
    alpha = (1 - confidence) / 2
    low, high = np.percentile(estimates, [100 * alpha, 100 * (1 - alpha)])
    return float(low), float(high)


def bootstrap_mean_ci(
    values: np.ndarray, reps: int = DEFAULT_REPS, seed: int = 0, confidence: float = CONFIDENCE
) -> tuple[float, float, float, int]:
    """(mean, CI low, CI high, n) of the finite entries: percentile bootstrap of the mean (NaNs if n = 0)."""
    values = _finite(values)
    n = len(values)
    if n == 0:
        return float("nan"), float("nan"), float("nan"), 0
    means = _resample(values, reps, np.random.default_rng(seed)).mean(axis=1)
    return (float(values.mean()), *_interval(means, confidence), n)


def trimmed_mean(values: np.ndarray, axis: int = -1) -> np.ndarray:
    """The 25 % trimmed mean (IQM) along ``axis``: ``int(0.25 n)`` lowest and highest cut, as scipy's trim_mean."""
    values = np.sort(np.asarray(values, dtype=np.float64), axis=axis)
    n = values.shape[axis]
    cut = int(0.25 * n)
    return np.take(values, np.arange(cut, n - cut), axis=axis).mean(axis=axis)


def iqm_ci(
    values: np.ndarray, reps: int = DEFAULT_REPS, seed: int = 0, confidence: float = CONFIDENCE
) -> tuple[float, float, float]:
    """(IQM, CI low, CI high) of the finite entries, percentile bootstrap; NaNs if fewer than 2."""
    values = _finite(values)
    if len(values) < 2:
        return float("nan"), float("nan"), float("nan")
    estimates = trimmed_mean(_resample(values, reps, np.random.default_rng(seed)), axis=1)
    return (float(trimmed_mean(values)), *_interval(estimates, confidence))


def improvement_probability(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 of each row pair: the Mann-Whitney U of x over y / (m n).

    Args:
        x: (..., m) samples of X.
        y: (..., n) samples of Y (same leading shape).

    Returns:
        (...,) probabilities, from the rank sums of each row of ``concat(x, y)`` (average ranks for ties).
    """
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    m, n = x.shape[-1], y.shape[-1]
    ranks = rankdata(np.concatenate([x, y], axis=-1), axis=-1)
    u = ranks[..., :m].sum(axis=-1) - m * (m + 1) / 2
    return u / (m * n)


def probability_of_improvement(
    x: np.ndarray,
    y: np.ndarray,
    higher_is_better: bool = True,
    reps: int = DEFAULT_REPS,
    seed: int = 0,
    confidence: float = CONFIDENCE,
) -> tuple[float, float, float]:
    """(P(X better than Y), CI low, CI high); x and y resampled independently; NaNs if either has < 2 values."""
    x, y = _finite(x), _finite(y)
    if len(x) < 2 or len(y) < 2:
        return float("nan"), float("nan"), float("nan")
    if not higher_is_better:
        x, y = -x, -y
    rng = np.random.default_rng(seed)
    xs, ys = _resample(x, reps, rng), _resample(y, reps, rng)
    batch = max(1, _BATCH_ELEMENTS // (len(x) + len(y)))
    estimates = np.concatenate(
        [improvement_probability(xs[i : i + batch], ys[i : i + batch]) for i in range(0, reps, batch)]
    )
    return (float(improvement_probability(x, y)), *_interval(estimates, confidence))


def ranked_metrics(table: pd.DataFrame) -> list[str]:
    """Metrics of :data:`METRICS` with a direction and at least one finite value in ``table``."""
    return [
        name
        for name, metric in METRICS.items()
        if metric.ranked and name in table and np.isfinite(table[name].to_numpy(dtype=float)).any()
    ]


def summarize(table: pd.DataFrame, reps: int = DEFAULT_REPS) -> pd.DataFrame:
    """One row per (label, metric of :data:`METRICS` in ``table``): label, metric, unit, n, mean, mean_low,
    mean_high (95 % bootstrap CI of the mean), iqm, iqm_low, iqm_high (its CI)."""
    rows = []
    for label, group in table.groupby("label", sort=False):
        for name, metric in METRICS.items():
            if name not in group:
                continue
            values = group[name].to_numpy(dtype=float)
            mean, low, high, n = bootstrap_mean_ci(values, reps)
            iqm, iqm_low, iqm_high = iqm_ci(values, reps)
            unit = metric.unit
            rows.append(
                dict(
                    label=label, metric=name, unit=unit, n=n, mean=mean, mean_low=low, mean_high=high,
                    iqm=iqm, iqm_low=iqm_low, iqm_high=iqm_high,
                )
            )  # fmt: skip
    return pd.DataFrame(rows)


def improvement_table(table: pd.DataFrame, reference: str, reps: int = DEFAULT_REPS) -> pd.DataFrame:
    """P(reference better than each other) per ranked metric, with its 95 % CI and sizes."""
    rows = []
    ref = table[table["label"] == reference]
    for name in ranked_metrics(table):
        higher = METRICS[name].higher_is_better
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
    for name, metric in METRICS.items():
        if not metric.ranked:
            continue
        rows = summary[(summary["metric"] == name) & (summary["n"] > 0)]
        if rows.empty:
            continue
        unit, higher = metric.unit, metric.higher_is_better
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
