"""The render stage of the robustness sweeps: plots, tables, JSON and the report's section."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..figures import pyplot
from ..stats.metrics import METRICS
from .summary import SIGNIFICANCE_NOTE, SweepVerdict
from .sweeps import Sweep

PLOTTED_METRICS = ("success", "peak_force")


def plot_sweep(summary: pd.DataFrame, sweep: Sweep, path: Path, metrics: Sequence[str] = PLOTTED_METRICS) -> Path:
    """Mean of each metric against the sweep's size, one line per configuration, 95 % bootstrap CIs as error bars
    and bands (learned gains solid, fixed dashed; markers only on a categorical axis); the nominal size is marked
    by a dotted line."""
    plt = pyplot()
    rows = summary[summary["sweep"] == sweep.name]
    labels = list(dict.fromkeys(rows["label"]))
    positions = (
        np.array([p.size for p in sweep.points], dtype=float)
        if sweep.numeric
        else np.arange(len(sweep.points), dtype=float)
    )
    span = float(np.ptp(positions)) if len(positions) > 1 and np.ptp(positions) > 0 else 1.0
    jitter = 0.012 * span * (np.arange(len(labels)) - (len(labels) - 1) / 2)  # overlapping lines stay visible
    fig, axes = plt.subplots(1, len(metrics), figsize=(5.2 * len(metrics), 4.2), squeeze=False)
    for ax, name in zip(axes[0], metrics, strict=True):
        for i, label in enumerate(labels):
            mine = rows[(rows["label"] == label) & (rows["metric"] == name)].set_index("point")
            mine = mine.reindex([p.token for p in sweep.points])
            mean = mine["mean"].to_numpy(dtype=float)
            low, high = mine["mean_low"].to_numpy(dtype=float), mine["mean_high"].to_numpy(dtype=float)
            gains = str(mine["gains"].dropna().iloc[0]) if mine["gains"].notna().any() else ""
            color, style = f"C{i % 10}", "-" if gains == "learned" else "--"
            err = np.nan_to_num(np.abs(np.stack([mean - low, high - mean])))
            x = positions + jitter[i]
            # Categorical points (model_error) get no connecting lines or bands: no size lies between them.
            fmt = "o" + style if sweep.numeric else "o"
            ax.errorbar(x, mean, yerr=err, fmt=fmt, color=color, capsize=3, ms=4, label=label)
            if sweep.numeric:
                ax.fill_between(x, low, high, color=color, alpha=0.12, lw=0)
        for point, x in zip(sweep.points, positions, strict=True):
            if point.nominal:
                ax.axvline(x, color="k", lw=0.8, ls=":")
        if not sweep.numeric:
            ax.set_xticks(positions, [p.label for p in sweep.points], rotation=20, ha="right", fontsize=8)
        if name == "success":
            ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel(sweep.axis)
        ax.set_ylabel(METRICS[name].title)
        ax.set_title(f"{name}: mean, 95 % bootstrap CI")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    n = int(rows["n"].max()) if len(rows) else 0
    fig.suptitle(f"robustness: {sweep.name} (n ≤ {n} episodes per point; nominal dotted)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _cell(rows: pd.DataFrame, label: str, token: str, metric: str) -> str:
    row = rows[(rows["label"] == label) & (rows["point"] == token) & (rows["metric"] == metric)]
    if row.empty or int(row["n"].iloc[0]) == 0:
        return "-"
    r = row.iloc[0]
    return f"{r['mean']:.3g} [{r['mean_low']:.3g}, {r['mean_high']:.3g}]"


def metric_table(summary: pd.DataFrame, sweep: Sweep, metric: str) -> pd.DataFrame:
    """Configurations x points: mean [95 % CI] of ``metric`` (for the report)."""
    rows = summary[summary["sweep"] == sweep.name]
    labels = list(dict.fromkeys(rows["label"]))
    data = {
        point.label + (" (nominal)" if point.nominal else ""): [
            _cell(rows, label, point.token, metric) for label in labels
        ]
        for point in sweep.points
    }
    return pd.DataFrame(data, index=pd.Index(labels, name="configuration"))


def _file_stem(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def _sweep_json(sweep: Sweep) -> dict[str, Any]:
    points = [
        {"token": p.token, "label": p.label, "size": p.size, "nominal": p.nominal, "overrides": dict(p.overrides)}
        for p in sweep.points
    ]
    return {"name": sweep.name, "description": sweep.description, "axis": sweep.axis, "unit": sweep.unit,
            "points": points}  # fmt: skip


def _verdict_json(verdict: SweepVerdict) -> dict[str, Any]:
    points = [
        {"point": label, "metric": v.metric, "best": v.best, "significant": v.significant, "ties": list(v.ties),
         "sentence": v.sentence}
        for label, v in verdict.point_verdicts
    ]  # fmt: skip
    return {
        "sweep": verdict.sweep,
        "best": verdict.best,
        "worst_success": verdict.worst_success,
        "not_significant": {k: list(p) for k, p in verdict.not_significant.items()},
        "sentence": verdict.sentence,
        "points": points,
    }


def report_blocks(results: Mapping[str, Any], sweeps: Sequence[Sweep]) -> list[tuple[str, Any]]:
    """The report's "Robustness" section (blocks for :func:`impedance_gym.eval.report.render.render`) from
    :func:`write_robustness`'s results."""
    summary = pd.DataFrame(results["summary"])
    blocks: list[tuple[str, Any]] = [
        ("h2", "Robustness"),
        (
            "p",
            f"The same configurations, re-run at each size of each sweep over {results['episodes_per_seed']} episodes "
            f"of each evaluation seed {results['seeds']} (n = {results['episodes_per_point']} per configuration and "
            f"size, the same episodes everywhere). Per-episode rows: robustness.csv; summary: robustness.json. "
            + SIGNIFICANCE_NOTE,
        ),
    ]
    by_name = {v["sweep"]: v for v in results["verdicts"]}
    for sweep in sweeps:
        verdict = by_name[sweep.name]
        blocks += [
            ("p", f"**{sweep.name}**: {sweep.description}."),
            ("p", verdict["sentence"]),
            ("ul", [f"{p['point']}: {p['sentence']}" for p in verdict["points"]]),
        ]
        for name in PLOTTED_METRICS:
            blocks += [
                ("p", f"{METRICS[name].title}, mean [95 % CI]:"),
                ("table", metric_table(summary, sweep, name)),
            ]
        blocks.append(("img", results["plots"][sweep.name]))
    return blocks
