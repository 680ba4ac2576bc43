"""Robustness sweeps (``impedance-gym eval --sweep``), by stage: :mod:`.sweeps` defines the sweeps and runs
them, :mod:`.summary` summarises and judges them, :mod:`.render` draws and reports them;
:func:`write_robustness` chains the three. See :mod:`.sweeps` for the sweeps themselves.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..configs.configuration import Configuration
from ..stats.statistics import DEFAULT_REPS, json_safe
from .render import PLOTTED_METRICS, _file_stem, _sweep_json, _verdict_json, metric_table, plot_sweep, report_blocks
from .summary import (
    SIGNIFICANCE_NOTE,
    SWEEP_METRICS,
    SweepVerdict,
    holds_up_best,
    summarize_sweeps,
    sweep_verdict,
)
from .sweeps import (
    HOLE_DEFAULT_NOISE_MM,
    PHYSICS_STEP_S,
    ROBOSUITE_ENVS,
    SWEEPS,
    TORQUE_NOISE_RATIO,
    Sweep,
    SweepKind,
    SweepPoint,
    env_name,
    ft_delay_point,
    ft_noise_point,
    hole_error_point,
    merge_env_kwargs,
    model_error_point,
    parse_sweep,
    parse_sweeps,
    point_configurations,
    run_sweeps,
)

__all__ = [
    "HOLE_DEFAULT_NOISE_MM",
    "PHYSICS_STEP_S",
    "PLOTTED_METRICS",
    "ROBOSUITE_ENVS",
    "SIGNIFICANCE_NOTE",
    "SWEEPS",
    "SWEEP_METRICS",
    "TORQUE_NOISE_RATIO",
    "Sweep",
    "SweepKind",
    "SweepPoint",
    "SweepVerdict",
    "env_name",
    "ft_delay_point",
    "ft_noise_point",
    "holds_up_best",
    "hole_error_point",
    "merge_env_kwargs",
    "metric_table",
    "model_error_point",
    "parse_sweep",
    "parse_sweeps",
    "plot_sweep",
    "point_configurations",
    "report_blocks",
    "run_sweeps",
    "summarize_sweeps",
    "sweep_verdict",
    "write_robustness",
]


def write_robustness(
    out: Path,
    configs: Sequence[Configuration],
    sweeps: Sequence[Sweep],
    seeds: Sequence[int],
    episodes: int,
    reps: int = DEFAULT_REPS,
    log: Callable[[str], None] | None = None,
    workers: int = 1,
) -> dict[str, Any]:
    """Run the sweeps and write ``robustness.csv``, ``robustness.json`` and ``robustness_<sweep>.png`` into ``out``;
    returns robustness.json's content (its ``"plots"`` are file names in ``out``). Rollouts in ``workers`` processes."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = run_sweeps(configs, sweeps, seeds, episodes, log, workers)
    table.to_csv(out / "robustness.csv", index=False)
    summary = summarize_sweeps(table, reps)
    gains_of = {c.label: c.gains for c in configs}
    found = [sweep_verdict(summary, sweep, gains_of) for sweep in sweeps]
    plots = {}
    for sweep in sweeps:
        name = f"robustness_{_file_stem(sweep.name)}.png"
        plot_sweep(summary, sweep, out / name)
        plots[sweep.name] = name
    results = {
        "episodes_per_seed": episodes,
        "seeds": list(seeds),
        "episodes_per_point": episodes * len(seeds),
        "bootstrap_reps": reps,
        "significance_rule": SIGNIFICANCE_NOTE,
        "sweeps": [_sweep_json(s) for s in sweeps],
        "verdicts": [_verdict_json(v) for v in found],
        "summary": summary.to_dict(orient="records"),
        "plots": plots,
    }
    (out / "robustness.json").write_text(json.dumps(json_safe(results), indent=1, default=str))
    return results
