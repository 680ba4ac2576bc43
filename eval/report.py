"""``impedance-gym eval``: run the configurations, then write the metrics, the plots and the reports.

A run directory holds:

* ``metrics.csv``: one row per episode and configuration (every metric of
  :data:`~impedance_gym.eval.metrics.METRICS`, units there);
* ``summary.csv``: per configuration and metric, n, mean with its 95 %
  bootstrap CI, IQM with its CI (rliable);
* ``results.json``: the run's settings, configurations, summary, probability
  of improvement, verdicts and first-episode profiles;
* ``bars.png``, ``profiles.png``, ``stiffness_vs_contact.png``;
* ``report.md`` and ``report.html``: the tables and who wins each metric;
* with ``--guard``: each configuration also with ``passivity="tank"`` ("<label> +tank") and a "Passivity
  guard" section (:mod:`impedance_gym.eval.guard`);
* with ``--sweep``: ``robustness.csv``, ``robustness.json``, ``robustness_<sweep>.png`` and a "Robustness"
  section (:mod:`impedance_gym.eval.robustness`); with ``--video N``: ``videos/*.mp4``
  (:mod:`impedance_gym.eval.video`).
"""

from __future__ import annotations

import html
import json
import re
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import plots
from .compare import (
    Configuration,
    agent_label,
    evaluate,
    grid_search,
    profiles,
    stiffness_levels,
)
from .metrics import DESCRIPTIVE, METRICS
from .statistics import (
    DEFAULT_REPS,
    RLIABLE_METRICS,
    Verdict,
    improvement_table,
    json_safe,
    summarize,
    verdicts,
)

SIGNIFICANCE_RULE = (
    "A configuration wins a metric significantly when the 95 % percentile-bootstrap CI of its mean overlaps "
    "no other configuration's CI; otherwise the difference is reported as not significant. Statistics pool "
    "all evaluation seeds; n is the number of episodes with a defined value (time to success only counts "
    "successful episodes, force RMSE only episodes with contact)."
)

TABLE_GROUPS = {
    "Task": ("success", "return", "time_to_success"),
    "Contact force": (
        "peak_force",
        "mean_force",
        "mean_contact_force",
        "over_limit_steps",
        "over_limit_impulse",
        "force_rmse",
    ),
    "Effort, smoothness and gains": ("energy", "rms_jerk", "mean_stiffness", "stiffness_std"),
}


def build_configurations(
    env_id: str,
    agents: list[str],
    baseline: bool,
    levels: list[str],
    grid: list[float] = (),
    grid_seeds: list[int] = (),
    grid_episodes: int = 10,
    grid_metric: str = "return",
    eval_seeds: list[int] = (),
) -> tuple[list[Configuration], dict[str, Any], dict[str, Any]]:
    """The configurations to run, the base env kwargs and the run's notes (models loaded, grid searches).

    Per agent: the agent as trained; if it learns gains, the agent at each fixed level. With ``baseline``:
    the scripted policy at each level (at the env's default fixed K* when no level is given). With a
    ``grid`` of K* values, each gain-learning agent and the baseline also run at the value with the best
    mean ``grid_metric`` over ``grid_episodes`` episodes of each of ``grid_seeds`` ("best fixed").

    Raises:
        ValueError: an agent trained on another env; nothing to evaluate.
    """
    import gymnasium as gym

    from ..policies import load

    configs: list[Configuration] = []
    base_kwargs: dict[str, Any] = {}
    notes: dict[str, Any] = {"models": {}, "grid_search": {}}
    searched: list[Configuration] = []
    for source in agents:
        agent = load(source)
        if agent.env_id != env_id:
            raise ValueError(f"agent {source!r} was trained on {agent.env_id!r}, not {env_id!r}")
        label = agent_label(agent, source)
        configs.append(Configuration(label, "agent", str(source), agent_gains=agent.config.gains))
        notes["models"][label] = str(agent.path)
        if agent.config.gains != "fixed":
            searched.append(configs[-1])
        if not base_kwargs:
            base_kwargs = {k: v for k, v in agent.env_kwargs.items() if k not in ("gains", "fixed_gains")}
        if agent.config.gains != "fixed" and levels:
            env = agent.make_env()
            try:
                values = stiffness_levels(env, levels)
            finally:
                env.close()
            for level, value in values.items():
                configs.append(
                    Configuration(f"{label} K={value:g} ({level})", "agent", str(source), value, level,
                                  agent_gains=agent.config.gains)
                )  # fmt: skip
    if baseline:
        env = gym.make(env_id, **base_kwargs)
        try:
            values = stiffness_levels(env, levels) if levels else {"default": None}
        finally:
            env.close()
        for level, value in values.items():
            shown = "default K" if value is None else f"K={value:g}"
            configs.append(
                Configuration(f"scripted {shown} ({level})", "baseline", env_id, value, level,
                              tuple(sorted(base_kwargs.items())))
            )  # fmt: skip
        searched.append(Configuration("scripted", "baseline", env_id, None, "", tuple(sorted(base_kwargs.items()))))
    if grid:
        if set(grid_seeds) & set(eval_seeds):
            raise ValueError(f"grid seeds {sorted(grid_seeds)} must be held out from the evaluation seeds")
        for template in searched:
            best, table = grid_search(template, list(grid), list(grid_seeds), grid_episodes, grid_metric)
            notes["grid_search"][template.label] = {
                "metric": grid_metric, "seeds": list(grid_seeds), "episodes_per_seed": grid_episodes, "best_K": best,
                "grid": table.to_dict(orient="records"),
            }  # fmt: skip
            same = next(
                (c.label for c in configs if (c.kind, c.source, c.fixed_K) == (template.kind, template.source, best)),
                None,
            )
            notes["grid_search"][template.label]["same_as"] = same
            if same is None:  # else that configuration already is the best fixed one
                configs.append(
                    Configuration(f"{template.label} K={best:g} (best fixed)", template.kind, template.source, best,
                                  "best fixed", template.env_kwargs)
                )  # fmt: skip
    if not configs:
        raise ValueError("nothing to evaluate: give --agents and/or --baseline")
    labels = [c.label for c in configs]
    if len(set(labels)) != len(labels):
        raise ValueError(f"two configurations share a label: {labels}")
    return configs, base_kwargs, notes


def _cell(rows: pd.DataFrame, label: str, metric: str) -> str:
    row = rows[(rows["label"] == label) & (rows["metric"] == metric)]
    if row.empty or int(row["n"].iloc[0]) == 0:
        return "-"
    r = row.iloc[0]
    return f"{r['mean']:.4g} [{r['mean_low']:.4g}, {r['mean_high']:.4g}] (n={int(r['n'])})"


def _summary_tables(summary: pd.DataFrame, labels: list[str]) -> dict[str, pd.DataFrame]:
    tables = {}
    for title, names in TABLE_GROUPS.items():
        names = [n for n in names if (summary["metric"] == n).any()]
        data = {f"{n} ({METRICS[n][0]})": [_cell(summary, label, n) for label in labels] for n in names}
        tables[title] = pd.DataFrame(data, index=pd.Index(labels, name="configuration"))
    return tables


def _iqm_table(summary: pd.DataFrame, labels: list[str]) -> pd.DataFrame:
    data = {}
    for name in RLIABLE_METRICS:
        rows = summary[(summary["metric"] == name) & np.isfinite(summary["iqm"].astype(float))]
        if rows.empty:
            continue
        column = []
        for label in labels:
            row = rows[rows["label"] == label]
            column.append(
                "-"
                if row.empty
                else f"{row['iqm'].iloc[0]:.4g} [{row['iqm_low'].iloc[0]:.4g}, "
                f"{row['iqm_high'].iloc[0]:.4g}] (n={int(row['n'].iloc[0])})"
            )
        data[f"{name} ({METRICS[name][0]})"] = column
    return pd.DataFrame(data, index=pd.Index(labels, name="configuration"))


def _poi_table(improvement: pd.DataFrame) -> pd.DataFrame:
    if improvement.empty:
        return improvement
    out = pd.DataFrame(
        {
            "metric": improvement["metric"],
            "other": improvement["other"],
            "P(reference better)": [
                f"{p:.3f} [{lo:.3f}, {hi:.3f}]"
                for p, lo, hi in zip(improvement["probability"], improvement["low"], improvement["high"], strict=True)
            ],
            "n (reference, other)": [
                f"{a}, {b}" for a, b in zip(improvement["n_reference"], improvement["n_other"], strict=True)
            ],
        }
    )
    return out.reset_index(drop=True)


def _markdown_table(frame: pd.DataFrame, index: bool = True) -> str:
    frame = frame.reset_index() if index else frame
    header = "| " + " | ".join(str(c) for c in frame.columns) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    body = ["| " + " | ".join(str(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([header, rule, *body])


def _bold_html(text: str) -> str:
    return re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", html.escape(text))


def render(blocks: list[tuple[str, Any]]) -> tuple[str, str]:
    """(Markdown, HTML) of blocks: ("h1"|"h2", text), ("p", text), ("ul", [text]), ("table", frame), ("img", file)."""
    md, body = [], []
    for kind, value in blocks:
        if kind in ("h1", "h2"):
            md.append(("# " if kind == "h1" else "## ") + value)
            body.append(f"<{kind}>{html.escape(value)}</{kind}>")
        elif kind == "p":
            md.append(value)
            body.append(f"<p>{_bold_html(value)}</p>")
        elif kind == "ul":
            md.append("\n".join(f"- {item}" for item in value))
            body.append("<ul>" + "".join(f"<li>{_bold_html(item)}</li>" for item in value) + "</ul>")
        elif kind == "table":
            md.append(_markdown_table(value, index=value.index.name is not None))
            body.append(value.to_html(index=value.index.name is not None, border=1))
        elif kind == "img":
            md.append(f"![{value}]({value})")
            body.append(f'<p><img src="{html.escape(value)}" alt="{html.escape(value)}" style="max-width:100%"></p>')
    style = "body{font-family:sans-serif;max-width:1200px;margin:auto}table{border-collapse:collapse;font-size:13px}"
    page = (
        f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>impedance-gym eval</title>"
        f"<style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )
    return "\n\n".join(md) + "\n", page


def run_eval(
    env_id: str,
    agents: list[str],
    baseline: bool,
    levels: list[str],
    episodes: int,
    seeds: list[int],
    out: Path,
    reps: int = DEFAULT_REPS,
    grid: list[float] = (),
    grid_seeds: list[int] = (100,),
    grid_episodes: int = 10,
    grid_metric: str = "return",
    sweeps: list[str] = (),
    sweep_episodes: int = 10,
    video: int = 0,
    guard: bool = False,
) -> dict[str, Any]:
    """Evaluate, then write the run directory ``out`` (see the module docstring); returns results.json's content.

    ``sweeps`` (names or ``NAME=TOKEN,...``, :mod:`impedance_gym.eval.robustness`) re-run the configurations over
    ``sweep_episodes`` episodes per seed at each size; ``video`` > 0 renders each configuration's first episodes.
    ``guard`` also runs every configuration with ``passivity="tank"`` (:mod:`impedance_gym.eval.guard`).
    """
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    chosen_sweeps = _check_extras(env_id, sweeps, sweep_episodes, video)
    if guard:
        from . import guard as passivity_guard

        passivity_guard.check_guard(env_id)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.time()
    configs, base_kwargs, notes = build_configurations(
        env_id, agents, baseline, levels, grid, grid_seeds, grid_episodes, grid_metric, eval_seeds=seeds
    )
    if guard:
        configs = configs + passivity_guard.guard_configurations(configs)
    table, records = evaluate(configs, seeds, episodes)
    labels = [c.label for c in configs]
    gains_of = {c.label: c.gains for c in configs}
    summary = summarize(table, reps)
    reference = next((c.label for c in configs if c.gains == "learned"), labels[0])
    improvement = improvement_table(table, reference, reps) if len(labels) > 1 else pd.DataFrame()
    found = verdicts(summary, gains_of)
    elapsed = time.time() - started

    table.to_csv(out / "metrics.csv", index=False)
    summary.to_csv(out / "summary.csv", index=False)
    plots.bars(summary, out / "bars.png")
    plots.episode_profiles(records, gains_of, out / "profiles.png")
    plots.stiffness_vs_contact(records, gains_of, out / "stiffness_vs_contact.png")

    settings = {
        "env_id": env_id,
        "episodes_per_seed": episodes,
        "seeds": list(seeds),
        "episodes_per_configuration": episodes * len(seeds),
        "bootstrap_reps": reps,
        "base_env_kwargs": base_kwargs,
        "seconds": round(elapsed, 1),
        "models": notes["models"],
        "grid_search": notes["grid_search"],
    }
    results = {
        "settings": settings,
        "significance_rule": SIGNIFICANCE_RULE,
        "configurations": [asdict(c) | {"gains": c.gains} for c in configs],
        "summary": summary.to_dict(orient="records"),
        "probability_of_improvement": improvement.to_dict(orient="records"),
        "verdicts": [asdict(v) for v in found],
        "profiles": profiles(records),
        "episodes": table.to_dict(orient="records"),
    }
    extra_blocks = _robustness_and_videos(out, configs, chosen_sweeps, seeds, episodes, sweep_episodes, video,
                                          reps, results)  # fmt: skip
    if guard:
        extra_blocks = passivity_guard.guard_section(table, records, configs, reps, results) + extra_blocks
    (out / "results.json").write_text(json.dumps(json_safe(results), indent=1, default=str))
    markdown, page = render(report_blocks(settings, configs, summary, improvement, reference, found) + extra_blocks)
    (out / "report.md").write_text(markdown)
    (out / "report.html").write_text(page)
    return results


def _check_extras(env_id: str, sweeps: list[str], sweep_episodes: int, video: int) -> list[Any]:
    """The parsed sweeps; raises ValueError (bad sweep, counts) or VideoUnavailableError before anything runs."""
    from .robustness import parse_sweeps

    if sweeps and sweep_episodes < 1:
        raise ValueError(f"sweep episodes must be at least 1, got {sweep_episodes}")
    if video < 0:
        raise ValueError(f"video must be a non-negative number of episodes, got {video}")
    if video:
        from .video import check_renderable

        check_renderable(env_id)
    return parse_sweeps(list(sweeps), env_id)


def _robustness_and_videos(
    out: Path,
    configs: list[Configuration],
    sweeps: list[Any],
    seeds: list[int],
    episodes: int,
    sweep_episodes: int,
    video: int,
    reps: int,
    results: dict[str, Any],
) -> list[tuple[str, Any]]:
    """Run the sweeps and render the videos (adding their entries to ``results``); the report blocks they add."""
    blocks: list[tuple[str, Any]] = []
    if sweeps:
        from . import robustness

        robust = robustness.write_robustness(out, configs, sweeps, seeds, sweep_episodes, reps)
        results["robustness"] = {"file": "robustness.json", "verdicts": [v["sentence"] for v in robust["verdicts"]]}
        blocks += robustness.report_blocks(robust, sweeps)
    if video:
        from .video import record_videos

        files = record_videos(configs, seeds, episodes, video, out / "videos")
        results["videos"] = [str(path.relative_to(out)) for path in files]
        blocks += [("h2", "Videos"), ("ul", results["videos"])]
    return blocks


def _tally(found: list[Verdict], gains_of: dict[str, str]) -> str:
    """One sentence: on which ranked metrics learned or fixed gains have the best mean, and where significantly."""
    parts = []
    for kind in ("learned", "fixed"):
        mine = [v for v in found if v.best and gains_of.get(v.best, "").startswith(kind)]
        won = [v.metric for v in mine if v.significant]
        parts.append(
            f"{kind} gains have the best mean on {len(mine)} of {len(found)} ranked metrics"
            + (f" ({', '.join(v.metric for v in mine)}), significantly on {', '.join(won) or 'none'}" if mine else "")
        )
    ties = [v.metric for v in found if not v.best]
    tail = f"; no winner (all equal) on {', '.join(ties)}" if ties else ""
    return "In short: " + "; ".join(parts) + tail + "."


def report_blocks(
    settings: dict[str, Any],
    configs: list[Configuration],
    summary: pd.DataFrame,
    improvement: pd.DataFrame,
    reference: str,
    found: list[Verdict],
) -> list[tuple[str, Any]]:
    """The report's content, in order (see :func:`render`)."""
    labels = [c.label for c in configs]
    n_episodes = settings["episodes_per_configuration"]
    blocks: list[tuple[str, Any]] = [
        ("h1", f"Evaluation on {settings['env_id']}"),
        (
            "p",
            f"{len(configs)} configurations, {settings['episodes_per_seed']} episodes per evaluation seed, seeds "
            f"{settings['seeds']}: n = {n_episodes} episodes per configuration (the same episodes for every "
            f"configuration). Wall time {settings['seconds']} s.",
        ),
        ("h2", "Who wins"),
        ("p", SIGNIFICANCE_RULE),
        ("ul", [v.sentence for v in found]),
        ("p", _tally(found, {c.label: c.gains for c in configs})),
        ("h2", "Configurations"),
        (
            "table",
            pd.DataFrame(
                {
                    "kind": [c.kind for c in configs],
                    "gains": [c.gains for c in configs],
                    "fixed K* (N/m)": ["-" if c.fixed_K is None else f"{c.fixed_K:g}" for c in configs],
                    "source": [c.source for c in configs],
                },
                index=pd.Index(labels, name="configuration"),
            ),
        ),
        (
            "p",
            "Fixed levels: medium is the env's default fixed K*, low a third of it, high three times it (clipped to "
            "the gain bounds). An agent at a fixed level keeps its trajectory; its damping ratio and M* are held "
            "at the env's default fixed values. Scripted baselines run in a gains='fixed' env at that K*.",
        ),
    ]
    if settings.get("models"):
        blocks.append(("p", "Agent models loaded:"))
        blocks.append(("ul", [f"{label}: {path}" for label, path in settings["models"].items()]))
    for label, search in settings.get("grid_search", {}).items():
        blocks.append(
            (
                "p",
                f"**Grid search for {label}**: K* with the best mean {search['metric']} over "
                f"{search['episodes_per_seed']} episodes of each held-out seed {search['seeds']} "
                f"(not the evaluation seeds): best K* = {search['best_K']:g}"
                + (
                    f", already evaluated as {search['same_as']}."
                    if search.get("same_as")
                    else f", evaluated as '{label} K={search['best_K']:g} (best fixed)'."
                ),
            )
        )
        grid = pd.DataFrame(search["grid"])
        grid.index = pd.Index([f"{k:g}" for k in grid.pop("K")], name="K* (N/m)")
        grid["mean"] = [f"{v:.4g}" for v in grid["mean"]]
        blocks.append(("table", grid.rename(columns={"mean": f"mean {search['metric']}"})))
    blocks.append(("h2", "Means with 95 % bootstrap CIs"))
    for title, frame in _summary_tables(summary, labels).items():
        blocks += [("p", f"**{title}**"), ("table", frame)]
    blocks += [
        ("h2", "IQM (rliable, 95 % stratified-bootstrap CIs)"),
        ("table", _iqm_table(summary, labels)),
        ("h2", f"Probability of improvement of {reference} (rliable)"),
        (
            "p",
            "P(a random episode of the reference is better than one of the other configuration), in the metric's "
            "better direction; ties count one half. 0.5 means no difference.",
        ),
    ]
    if not improvement.empty:
        blocks.append(("table", _poi_table(improvement)))
    blocks += [
        ("h2", "Plots"),
        ("img", "bars.png"),
        ("img", "profiles.png"),
        ("img", "stiffness_vs_contact.png"),
        (
            "p",
            "Robustness sweeps (model error, F/T noise and delay, hole-pose error) run only with --sweep. "
            + ", ".join(sorted(DESCRIPTIVE))
            + " describe the gains and are not ranked.",
        ),
    ]
    return blocks
