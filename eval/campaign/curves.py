"""Learned against fixed gains at a real budget (issue 13): one task's learning curves beside its oracle.

A campaign trains, for one task, a gain-learning agent and a fixed-gain agent (the same algorithm, budget and
hyperparameters; the fixed one holds the oracle's best fixed gains) over several seeds, with
``impedance-gym train --gains variable_kd fixed --seeds ... --out RUNS``. Each run keeps SB3's training
evaluations in ``RUNS/<gains>_seed<S>/eval/evaluations.npz``. This module draws them as learning curves,
per gains mode (the mean over seeds, and each seed thin), with the oracle run's best fixed gains and best
schedule (on the scripted trajectory, :mod:`impedance_gym.eval.oracle`) as horizontal lines at their
evaluation means.

``impedance-gym campaign --runs RUNS --oracle ORACLE_DIR --metric success --png FILE``
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from ..configs.candidates import oracle_run
from ..errors import OracleError
from ..figures import pyplot

RUN_NAME = re.compile(r"^(?P<gains>[a-z_]+)_seed(?P<seed>\d+)$")
CURVE_METRICS = {"success": "successes", "return": "results"}
"""Curve metric -> the evaluations.npz array holding it (per evaluation, per episode)."""


class CampaignError(OracleError):
    """A campaign folder without runs, or a metric the curves cannot draw."""


def training_curves(runs: Path | str, metric: str = "success") -> dict[str, dict[int, tuple[np.ndarray, np.ndarray]]]:
    """gains mode -> seed -> (env steps (k,), the metric's mean over each evaluation's episodes (k,)).

    Raises:
        CampaignError: an unknown metric, or no ``<gains>_seed<S>/eval/evaluations.npz`` under ``runs``.
    """
    if metric not in CURVE_METRICS:
        raise CampaignError(f"curve metric must be one of {list(CURVE_METRICS)}, got {metric!r}")
    curves: dict[str, dict[int, tuple[np.ndarray, np.ndarray]]] = {}
    for run in sorted(Path(runs).iterdir()) if Path(runs).is_dir() else ():
        match, path = RUN_NAME.match(run.name), run / "eval" / "evaluations.npz"
        if match is None or not path.is_file():
            continue
        data = np.load(path)
        if CURVE_METRICS[metric] not in data:
            continue
        values = np.asarray(data[CURVE_METRICS[metric]], dtype=float).mean(axis=1)
        curves.setdefault(match["gains"], {})[int(match["seed"])] = (np.asarray(data["timesteps"]), values)
    if not curves:
        raise CampaignError(f"no training evaluations under {str(runs)!r} (<gains>_seed<S>/eval/evaluations.npz)")
    return curves


def oracle_levels(oracle_dir: Path | str, metric: str = "success") -> dict[str, float]:
    """``{"best fixed": mean, "best schedule": mean}`` of ``metric`` on the oracle run's evaluation episodes."""
    results, best_fixed, best_schedule = oracle_run(oracle_dir)
    means = {(row["label"], row["metric"]): row["mean"] for row in results["summary"]}
    return {
        name: float(means[(candidate.label, metric)])
        for name, candidate in (("best fixed", best_fixed), ("best schedule", best_schedule))
    }


def plot_campaign(
    runs: Path | str, oracle_dir: Path | str | None, path: Path | str, metric: str = "success", title: str = ""
) -> dict[str, Any]:
    """Draw the learning curves of every gains mode under ``runs`` with the oracle's lines; save ``path`` (PNG).

    Returns:
        what was drawn: ``{"curves": {gains: {seed: {"steps": [...], metric: [...]}}}, "oracle": {...}}``.
    """
    plt = pyplot()
    curves = training_curves(runs, metric)
    levels = oracle_levels(oracle_dir, metric) if oracle_dir is not None else {}
    figure, axis = plt.subplots(figsize=(7.5, 4.2))
    colours = {
        "variable_kd": "tab:blue",
        "variable_full": "tab:purple",
        "variable_k": "tab:cyan",
        "fixed": "tab:orange",
    }
    for gains, seeds in curves.items():
        colour = colours.get(gains, "tab:gray")
        for steps, values in seeds.values():
            axis.plot(steps, values, color=colour, alpha=0.3, linewidth=0.8)
        length = min(len(values) for _, values in seeds.values())
        steps = next(iter(seeds.values()))[0][:length]
        mean = np.mean([values[:length] for _, values in seeds.values()], axis=0)
        axis.plot(steps, mean, color=colour, linewidth=2, label=f"{gains} agent (mean of {len(seeds)} seeds)")
    for (name, value), style in zip(levels.items(), ("--", ":"), strict=True):
        axis.axhline(value, color="black", linestyle=style, linewidth=1.2, label=f"oracle {name}: {value:.3g}")
    axis.set_xlabel("env steps")
    axis.set_ylabel(f"training evaluation {metric}")
    axis.set_title(title or f"{Path(runs).name}: learned against fixed gains")
    axis.grid(alpha=0.3)
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    drawn = {
        gains: {seed: {"steps": steps.tolist(), metric: values.tolist()} for seed, (steps, values) in seeds.items()}
        for gains, seeds in curves.items()
    }
    return {"curves": drawn, "oracle": levels}
