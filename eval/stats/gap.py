"""The gap rule: a schedule against the best fixed gains on one metric, paired over the same episodes.

The paired difference ``schedule - fixed`` over the episodes where both are finite, with a 95 %
percentile-bootstrap CI (:func:`~impedance_gym.eval.stats.statistics.bootstrap_mean_ci`). A **gap** is an
improvement of at least :data:`GAP_THRESHOLD` (20 %) relative to the fixed gains' mean, in the metric's better
direction, with the CI of the paired difference excluding 0 on that side. With a fixed mean of 0 any
significant improvement counts as a gap. The oracle (:mod:`impedance_gym.eval.oracle`) judges its schedules by
it; :mod:`impedance_gym.eval.stats.paired` reuses its paired CI.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from ..errors import OracleError
from .metrics import METRICS
from .statistics import DEFAULT_REPS, bootstrap_mean_ci

GAP_THRESHOLD = 0.2
"""Smallest relative improvement of the best schedule over the best fixed gains that counts as a gap."""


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


def fmt(value: float) -> str:
    """``value`` to 4 significant digits; ``nan``, ``+inf`` or ``-inf`` when not finite."""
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
        f"**{metric}** ({unit}, {direction} is better): {schedule} {fmt(schedule_mean)} vs {fixed} "
        f"{fmt(fixed_mean)}, paired difference {fmt(diff)} [{fmt(low)}, {fmt(high)}] (n = {n}), "
        f"{fmt(100 * relative)} % relative: **{'gap' if gap else 'no gap'}**"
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
