"""The summarise stage of the robustness sweeps: means with CIs per (sweep, point, configuration), verdicts."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..stats.metrics import METRICS, sweep_metrics
from ..stats.statistics import DEFAULT_REPS, Verdict, bootstrap_mean_ci, verdicts
from .sweeps import Sweep

SWEEP_METRICS = tuple(m.name for m in sweep_metrics())
"""Metrics summarised and judged at each sweep point, in "holds up best" order (``Metric.sweep`` in
:data:`~impedance_gym.eval.stats.metrics.METRICS`)."""

SIGNIFICANCE_NOTE = (
    "At each size, a configuration wins a metric significantly when the 95 % bootstrap CI of its mean overlaps no "
    "other's (the main comparison's rule); otherwise the difference is not significant. A configuration holds up "
    "best when its worst mean success over the sweep's sizes is the highest (ties: lowest worst mean peak force, "
    "then highest worst mean return)."
)


def summarize_sweeps(table: pd.DataFrame, reps: int = DEFAULT_REPS) -> pd.DataFrame:
    """One row per (sweep, point, configuration, metric of :data:`SWEEP_METRICS`), in run order: sweep, point,
    point_label, size, nominal, label, gains, metric, unit, n, mean, mean_low, mean_high (95 % bootstrap CI)."""
    rows = []
    keys = ["sweep", "point", "point_label", "size", "nominal", "label", "gains"]
    for key, group in table.groupby(keys, sort=False):
        for name in SWEEP_METRICS:
            mean, low, high, n = bootstrap_mean_ci(group[name].to_numpy(dtype=float), reps)
            rows.append(dict(zip(keys, key, strict=True)) | dict(
                metric=name, unit=METRICS[name].unit, n=n, mean=mean, mean_low=low, mean_high=high,
            ))  # fmt: skip
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class SweepVerdict:
    """What one sweep shows.

    Attributes:
        sweep: its name.
        best: the configuration that holds up best (:func:`holds_up_best`), "" with fewer than two.
        worst_success: configuration -> its lowest mean success over the points.
        point_verdicts: (point label, verdict) per point and metric of :data:`SWEEP_METRICS`, in point order.
        not_significant: metric -> point labels where its best configuration does not win significantly.
        sentence: the plain-language statement.
    """

    sweep: str
    best: str
    worst_success: dict[str, float]
    point_verdicts: tuple[tuple[str, Verdict], ...]
    not_significant: dict[str, tuple[str, ...]]
    sentence: str


def _finite_means(rows: pd.DataFrame, metric: str) -> np.ndarray:
    values = rows.loc[rows["metric"] == metric, "mean"].to_numpy(dtype=float)
    return values[np.isfinite(values)]


def _rank_key(worst: tuple[float, ...]) -> tuple[float, ...]:
    """Worst-case means signed so that larger is better, in :data:`SWEEP_METRICS` order."""
    return tuple(METRICS[name].key(value) for name, value in zip(SWEEP_METRICS, worst, strict=True))


def holds_up_best(summary: pd.DataFrame) -> tuple[str, dict[str, tuple[float, ...]]]:
    """(label, label -> worst mean of each of :data:`SWEEP_METRICS`) over one sweep's points.

    Worst is in each metric's direction (:meth:`~impedance_gym.eval.stats.metrics.Metric.worst`; NaN means skipped).
    The best compares the worst cases in :data:`SWEEP_METRICS` order (by default: highest worst success, then
    lowest worst peak force, then highest worst return).
    """
    worst = {
        label: tuple(METRICS[name].worst(_finite_means(group, name)) for name in SWEEP_METRICS)
        for label, group in summary.groupby("label", sort=False)
    }
    best = max(worst, key=lambda label: _rank_key(worst[label]))
    return best, worst


def sweep_verdict(summary: pd.DataFrame, sweep: Sweep, gains_of: Mapping[str, str]) -> SweepVerdict:
    """:class:`SweepVerdict` of one sweep from :func:`summarize_sweeps` rows (any sweeps; this one is picked)."""
    rows = summary[summary["sweep"] == sweep.name]
    labels = list(dict.fromkeys(rows["label"]))
    found: list[tuple[str, Verdict]] = []
    not_significant: dict[str, list[str]] = {name: [] for name in SWEEP_METRICS}
    for point in sweep.points:
        at = rows[rows["point"] == point.token]
        for verdict in verdicts(at, dict(gains_of)):
            found.append((point.label, verdict))
            if not verdict.significant:
                not_significant[verdict.metric].append(point.label)
    if len(labels) < 2:
        only = labels[0] if labels else "nothing"
        sentence = f"**{sweep.name}**: only one configuration ({only}), so there is nothing to compare."
        return SweepVerdict(sweep.name, "", {}, tuple(found), {k: tuple(v) for k, v in not_significant.items()},
                            sentence)  # fmt: skip
    best, worst = holds_up_best(rows)
    ranked = sorted(worst, key=lambda label: _rank_key(worst[label]), reverse=True)
    runner = ranked[1]

    def describe(label: str) -> str:
        units = {
            name: "" if METRICS[name].unit in ("-", "fraction") else f" {METRICS[name].unit}" for name in SWEEP_METRICS
        }
        return ", ".join(
            f"worst mean {name} {value:.4g}{units[name]}"
            for name, value in zip(SWEEP_METRICS, worst[label], strict=True)
        )

    sizes = ", ".join(p.label for p in sweep.points)
    if worst[best] == worst[runner]:
        tied = [label for label in ranked if worst[label] == worst[best]]
        head = f"**{sweep.name}** (sizes {sizes}): {', '.join(tied)} hold up equally ({describe(best)})."
    else:
        decided = next(
            name for name, a, b in zip(SWEEP_METRICS, worst[best], worst[runner], strict=True) if a != b
        )  # the first criterion that separates them
        head = (
            f"**{sweep.name}** (sizes {sizes}): **{best}** ({gains_of.get(best, '?')} gains) holds up best "
            f"({describe(best)}); next is {runner} ({describe(runner)}), decided on worst mean {decided}."
        )
    parts = [head]
    for name in SWEEP_METRICS:
        parts.append(_significance_sentence(name, [(label, v) for label, v in found if v.metric == name], sweep))
    success_at = SWEEP_METRICS.index("success") if "success" in SWEEP_METRICS else 0
    return SweepVerdict(sweep.name, best, {k: v[success_at] for k, v in worst.items()}, tuple(found),
                        {k: tuple(v) for k, v in not_significant.items()}, " ".join(parts))  # fmt: skip


def _significance_sentence(metric: str, point_verdicts: Sequence[tuple[str, Verdict]], sweep: Sweep) -> str:
    """Where ``metric``'s best configuration wins significantly, where not, and where all are equal."""
    same = [label for label, v in point_verdicts if not v.best]
    weak = [label for label, v in point_verdicts if v.best and not v.significant]
    strong = [label for label, v in point_verdicts if v.significant]
    if len(same) == len(sweep.points):
        return f"{metric}: every configuration has the same value at every size."
    pieces = []
    if strong:
        pieces.append(f"the best wins significantly at {', '.join(strong)}")
    if weak:
        pieces.append(f"differences are **not significant** at {', '.join(weak)}")
    if same:
        pieces.append(f"all are equal at {', '.join(same)}")
    if not point_verdicts:
        pieces.append("no data")
    return f"{metric}: " + "; ".join(pieces) + "."
