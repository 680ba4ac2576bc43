"""Paired differences of every configuration of an evaluation against one reference (issue 13's tables).

``impedance-gym eval`` meets every configuration with the same episodes (episode i of seed s is reset with
seed ``1000 s + i``), so each configuration's value on an episode can be paired with the reference's on the
same episode. The difference ``other - reference`` is averaged over the pairs where both are finite, with
the 95 % percentile-bootstrap CI of :func:`impedance_gym.eval.stats.gap.gap_verdict`. A difference is called
significant when that CI excludes 0.

``impedance-gym paired --eval EVAL_DIR --reference "oracle best fixed" --metric success`` prints a markdown
table from ``EVAL_DIR/metrics.csv`` (:func:`paired_report`).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..errors import OracleError
from .gap import gap_verdict
from .metrics import METRICS
from .statistics import DEFAULT_REPS

EPISODE_KEYS = ("seed", "episode")


class PairingError(OracleError):
    """No configuration matches the reference, several do, the episodes do not pair, or there is no metrics.csv."""


def paired_differences(
    table: pd.DataFrame, reference: str, metric: str = "success", reps: int = DEFAULT_REPS
) -> pd.DataFrame:
    """One row per configuration other than the reference: ``label, n, mean, reference_mean, diff, low, high,
    significant`` for ``metric`` (``diff = mean(other - reference)`` over the paired episodes, in the metric's
    unit; ``low, high`` its 95 % CI).

    Args:
        table: per-episode rows with ``label``, ``seed``, ``episode`` and ``metric`` (an eval's ``metrics.csv``).
        reference: the start of exactly one label, e.g. ``"oracle best fixed"``.

    Raises:
        PairingError: no label or several labels start with ``reference``, or a configuration's episodes
            differ from the reference's.
        OracleError: an unknown metric.
    """
    if metric not in METRICS:
        raise OracleError(f"unknown metric {metric!r}; expected one of {sorted(METRICS)}")
    labels = list(dict.fromkeys(table["label"]))
    matches = [label for label in labels if label.startswith(reference)]
    if len(matches) != 1:
        raise PairingError(f"{len(matches)} labels start with {reference!r} (exactly one must); labels: {labels}")
    ref = table[table["label"] == matches[0]].set_index(list(EPISODE_KEYS)).sort_index()
    rows = []
    for label in labels:
        if label == matches[0]:
            continue
        other = table[table["label"] == label].set_index(list(EPISODE_KEYS)).sort_index()
        if not other.index.equals(ref.index):
            raise PairingError(f"{label!r} was not evaluated on the reference's episodes")
        verdict = gap_verdict(metric, other[metric].to_numpy(float), ref[metric].to_numpy(float), reps=reps)
        rows.append(
            dict(
                label=label, n=verdict.n, mean=verdict.schedule_mean, reference_mean=verdict.fixed_mean,
                diff=verdict.diff, low=verdict.diff_low, high=verdict.diff_high,
                significant=bool(verdict.diff_low > 0 or verdict.diff_high < 0),
            )
        )  # fmt: skip
    return pd.DataFrame(rows, columns=["label", "n", "mean", "reference_mean", "diff", "low", "high", "significant"])


def markdown(differences: pd.DataFrame, reference: str, metric: str) -> str:
    """The rows of :func:`paired_differences` as a markdown table."""
    lines = [
        f"| configuration | n | {metric} | minus {reference} (paired, 95 % CI) |",
        "|---|---:|---:|---|",
    ]
    for row in differences.itertuples():
        mark = "**" if row.significant else ""  # bold: the CI excludes 0
        difference = f"{mark}{row.diff:+.3g} [{row.low:+.3g}, {row.high:+.3g}]{mark}"
        lines.append(f"| {row.label} | {row.n} | {row.mean:.3g} | {difference} |")
    return "\n".join(lines)


def paired_report(eval_dir: Path | str, reference: str, metric: str = "success", reps: int = DEFAULT_REPS) -> str:
    """The markdown table of :func:`paired_differences` over ``eval_dir/metrics.csv`` (an eval's ``--out``).

    Raises:
        PairingError: no ``metrics.csv`` in ``eval_dir``, or the reference or the episodes do not pair.
        OracleError: an unknown metric.
    """
    path = Path(eval_dir) / "metrics.csv"
    if not path.is_file():
        raise PairingError(f"no {path}")
    return markdown(paired_differences(pd.read_csv(path), reference, metric, reps), reference, metric)
