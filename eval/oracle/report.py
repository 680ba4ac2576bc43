"""The oracle's report: its headline table and the blocks of ``report.md`` and ``report.html``."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import pandas as pd

from ..stats.gap import GapVerdict, fmt
from ..stats.metrics import METRICS
from ..stats.statistics import json_safe


def _cell(summary: pd.DataFrame, label: str, metric: str) -> str:
    row = summary[(summary["label"] == label) & (summary["metric"] == metric)]
    if row.empty or int(row["n"].iloc[0]) == 0:
        return "-"
    r = row.iloc[0]
    return f"{r['mean']:.4g} [{r['mean_low']:.4g}, {r['mean_high']:.4g}] (n={int(r['n'])})"


def oracle_table(
    summary: pd.DataFrame,
    found: Sequence[GapVerdict],
    labels: Sequence[str],
    metrics: Sequence[str],
    reference_name: str = "best fixed",
):
    """The headline table: a row per configuration (mean [95 % CI] (n)) and per schedule a row of paired
    differences against the best fixed gains (named ``reference_name`` in the row), with the relative change and
    the verdict."""
    rows = {label: {METRICS[m].title: _cell(summary, label, m) for m in metrics} for label in labels}
    for schedule in dict.fromkeys(v.schedule for v in found):
        row = {}
        for v in (v for v in found if v.schedule == schedule):
            row[METRICS[v.metric].title] = (
                f"{fmt(v.diff)} [{fmt(v.diff_low)}, {fmt(v.diff_high)}] (n={v.n}), {fmt(100 * v.relative)} %: "
                f"{'GAP' if v.gap else 'no gap'}"
            )
        rows[f"{schedule} - {reference_name}"] = row
    frame = pd.DataFrame.from_dict(rows, orient="index")
    frame.index.name = "configuration / paired difference"
    return frame


def report_blocks(
    results, candidates, summary, found, grid_table, search_table, found_traj=()
) -> list[tuple[str, Any]]:
    """The report's blocks (see :func:`impedance_gym.eval.report.render.render`); with ``results["trajectory"]``
    (issue 27) a section on the force-aware lines, ``found_traj`` their paired differences."""
    s = results["settings"]
    steps = s["env_steps"]
    labels = [c.label for c in candidates]
    blocks: list[tuple[str, Any]] = [
        ("h1", f"Oracle on {s['env_id']}"),
        (
            "p",
            f"The scripted trajectory, unchanged, in gains mode {s['gains']}, with the best fixed gains of a "
            f"{s['grid_points']}-point grid, the hand-written schedule and a CMA-ES-optimised schedule. "
            f"n = {s['episodes_per_configuration']} evaluation episodes per configuration (seed "
            f"{s['seeds']['evaluation']}: the same episodes for all; no choice saw them). Wall time "
            f"{s['seconds']} s.",
        ),
        ("h2", "Verdict (best schedule, chosen on the selection episodes: " + results["best_schedule"] + ")"),
        (
            "p",
            f"A gap is an improvement of at least {100 * s['gap_threshold']:g} % relative to the best fixed gains, "
            "with the 95 % bootstrap CI of the paired difference (same episodes) excluding 0 on the better side.",
        ),
        ("ul", results["verdicts"]),
        ("h2", "Headline table (means with 95 % bootstrap CIs; paired differences schedule - best fixed)"),
        ("table", oracle_table(summary, found, labels, s["headline"])),
        ("h2", "How each was chosen"),
        (
            "ul",
            [
                f"Best fixed: the grid point with the best selection score ({', '.join(s['objective'])}, then mean "
                f"return) over "
                f"{s['select_episodes']} selection episodes (seed {s['seeds']['selection']}): {labels[0]}. Grid: "
                f"{steps.get('grid', 0)} env steps.",
                f"Optimised: optuna CmaEsSampler (seed {s['sampler_seed']}, popsize {s['popsize'] or 'default'}), "
                f"warm-started at the hand schedule, maximising the mean {s['search_metric']} over "
                f"{s['search_episodes']} search "
                f"episodes (seed {s['seeds']['search']}) per trial; budget {s['search_budget_steps']} env steps, "
                f"spent {steps.get('search', 0)} in {s['search_trials']} trials. The top {s['top_k']} trials re-run "
                f"on the selection episodes; the best by the selection score is shown.",
                f"Selection (hand schedule and top trials): {steps.get('selection', 0)} env steps; evaluation: "
                f"{steps.get('evaluation', 0)} env steps.",
                f"Selection scores ({', '.join(s['objective'])}, return; lower-is-better metrics negated): best fixed "
                f"{results['selection']['best_fixed']}, hand "
                f"{results['selection']['hand']}, optimised {results['selection']['optimised']}.",
            ],
        ),
        ("h2", "Configurations"),
        ("ul", [json.dumps(json_safe(c.describe())) for c in candidates]),
        ("h2", "All metrics (means with 95 % bootstrap CIs)"),
        ("table", oracle_table(summary, [], labels, [m for m in METRICS if (summary["metric"] == m).any()])),
        ("h2", "Fixed-gain grid (selection episodes)"),
        ("table", grid_table.set_index("label")),
        ("h2", "Plots"),
        ("img", "bars.png"),
        ("img", "gains_vs_force.png"),
    ]
    if "trajectory" in results:
        blocks[7:7] = trajectory_blocks(results, summary, found_traj)
    best = search_table.sort_values("score", ascending=False).head(10)
    blocks += [("h2", "CMA-ES trials (best 10 by search score; all in search.csv)"), ("table", best.set_index("trial"))]
    return blocks


def trajectory_blocks(results, summary, found_traj) -> list[tuple[str, Any]]:
    """The force-aware section: the verdicts (trajectory-proof gap, trajectory gap, no gap) and the paired
    differences against the best fixed gains with the best trajectory."""
    s, t = results["settings"], results["trajectory"]
    steps = s["env_steps"]
    reference = t["best_fixed"]
    return [
        ("h2", "Force-aware trajectory (issue 27): trajectory gap or trajectory-proof gap"),
        (
            "p",
            f"The fixed gains and the trajectory family {t['family']} (a guarded approach, then admittance on the "
            f"measured force; it reads only the observation) were searched jointly by CMA-ES from the best grid "
            f"point and the family's defaults ({t['search_trials']['fixed_traj']} trials, "
            f"{steps.get('search_fixed_traj', 0)} env steps); the schedule family and the same trajectory "
            f"params jointly from the best scripted schedule ({t['search_trials']['optimised_traj']} trials, "
            f"{steps.get('search_schedule_traj', 0)} env steps); budget {s['search_budget_steps']} env steps each, "
            f"as the scripted schedule's. Top {s['top_k']} trials of each re-run on the selection episodes "
            f"({steps.get('selection_traj', 0)} env steps); their evaluation {steps.get('evaluation_traj', 0)} env "
            f"steps. Best fixed gains on the force-aware trajectory: "
            f"{reference}. Best schedule, any trajectory (the better on the selection episodes of the scripted and "
            f"the force-aware schedule): {t['best_schedule_any']}. A **trajectory-proof gap** is a gap (the rule "
            f"above) of that schedule over both fixed lines (scripted and force-aware); a **trajectory gap** is a "
            f"gap on the scripted trajectory that does not survive the force-aware fixed line.",
        ),
        ("ul", t["sentences"]),
        ("table", oracle_table(summary, found_traj, [], s["headline"], reference_name="best fixed, force-aware")),
    ]
