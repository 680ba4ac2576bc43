"""The content stage of an evaluation report: what the report says, as blocks for :mod:`~.render`.

:func:`report_blocks` orders them: the short verdict (:func:`headline_lines`), the headline figure, who wins
each metric, the tables of means with CIs per metric group (:data:`~impedance_gym.eval.stats.metrics.METRICS`
decides the groups, units and directions), the configurations, IQM and probability of improvement, the
other figures.
"""

from __future__ import annotations

from typing import Any

import pandas as pd

from ..configs.configuration import Configuration
from ..stats.metrics import DESCRIPTIVE, METRICS, TABLE_GROUPS
from ..stats.statistics import Verdict
from .plots import HEADLINE_METRICS, headline_rank

SIGNIFICANCE_RULE = (
    "A configuration wins a metric significantly when the 95 % percentile-bootstrap CI of its mean overlaps "
    "no other configuration's CI; otherwise the difference is reported as not significant. Statistics pool "
    "all evaluation seeds; n is the number of episodes with a defined value (time to success only counts "
    "successful episodes, force RMSE only episodes with contact)."
)


def _cell(rows: pd.DataFrame, label: str, metric: str, stat: str = "mean") -> str:
    row = rows[(rows["label"] == label) & (rows["metric"] == metric)]
    if row.empty or int(row["n"].iloc[0]) == 0 or pd.isna(row[stat].iloc[0]):
        return "-"
    r = row.iloc[0]
    return f"{r[stat]:.4g} [{r[f'{stat}_low']:.4g}, {r[f'{stat}_high']:.4g}]"


def _summary_tables(summary: pd.DataFrame, labels: list[str]) -> dict[str, pd.DataFrame]:
    """Table group -> configurations x metrics of that group (:data:`METRICS`), ``mean [95 % CI]``; plus n."""
    n = summary.groupby("label", sort=False)["n"].max()
    tables = {}
    for group in TABLE_GROUPS:
        names = [m.name for m in METRICS.values() if m.group == group and (summary["metric"] == m.name).any()]
        if not names:
            continue
        data = {"n (episodes)": [int(n.get(label, 0)) for label in labels]}
        data |= {METRICS[name].title: [_cell(summary, label, name) for label in labels] for name in names}
        tables[group] = pd.DataFrame(data, index=pd.Index(labels, name="configuration"))
    return tables


def _iqm_table(summary: pd.DataFrame, labels: list[str]) -> pd.DataFrame:
    names = [m.name for m in METRICS.values() if m.ranked and (summary["metric"] == m.name).any()]
    data = {METRICS[name].title: [_cell(summary, label, name, "iqm") for label in labels] for name in names}
    return pd.DataFrame(data, index=pd.Index(labels, name="configuration"))


def _poi_table(improvement: pd.DataFrame) -> pd.DataFrame:
    if improvement.empty:
        return improvement
    out = pd.DataFrame(
        {
            "metric": [METRICS[m].title for m in improvement["metric"]],
            "other configuration": improvement["other"],
            "P(reference better) [95 % CI]": [
                f"{p:.3f} [{lo:.3f}, {hi:.3f}]"
                for p, lo, hi in zip(improvement["probability"], improvement["low"], improvement["high"], strict=True)
            ],
            "n (reference, other)": [
                f"{a}, {b}" for a, b in zip(improvement["n_reference"], improvement["n_other"], strict=True)
            ],
        }
    )
    return out.reset_index(drop=True)


def _fmt_ci(summary: pd.DataFrame, label: str, metric: str) -> str:
    row = summary[(summary["label"] == label) & (summary["metric"] == metric)]
    if row.empty or int(row["n"].iloc[0]) == 0:
        return "-"
    r = row.iloc[0]
    precision = ".2f" if METRICS[metric].unit == "fraction" else ".3g"
    return f"{r['mean']:{precision}} [{r['mean_low']:{precision}}, {r['mean_high']:{precision}}]"


def _separated(summary: pd.DataFrame, a: str, b: str, metric: str) -> bool:
    """The 95 % CIs of a's and b's means do not overlap (the significance rule)."""
    ra = summary[(summary["label"] == a) & (summary["metric"] == metric)]
    rb = summary[(summary["label"] == b) & (summary["metric"] == metric)]
    if ra.empty or rb.empty:
        return False
    ra, rb = ra.iloc[0], rb.iloc[0]
    return bool(ra["mean_low"] > rb["mean_high"] or rb["mean_low"] > ra["mean_high"])


def headline_lines(summary: pd.DataFrame, configs: list[Configuration]) -> list[str]:
    """The short verdict: per headline metric (success, peak force), the best learned-gain configuration
    against the best other one, with CIs and whether the difference is significant; then the overall best."""
    labels = [c.label for c in configs]
    family_of = {c.label: c.family for c in configs}
    ranked = headline_rank(summary, labels)
    learned = [label for label in ranked if family_of[label] == "learned"]
    others = [label for label in ranked if family_of[label] != "learned"]
    lines = []
    if learned and others:
        a, b = learned[0], others[0]
        for metric in HEADLINE_METRICS:
            if not (summary["metric"] == metric).any():
                continue
            m = METRICS[metric]
            mean = {x: float(summary[(summary["label"] == x) & (summary["metric"] == metric)]["mean"].iloc[0])
                    for x in (a, b)}  # fmt: skip
            if mean[a] == mean[b]:
                relation = "equal"
            else:
                relation = "better" if m.key(mean[a]) > m.key(mean[b]) else "worse"
            significance = (
                "significant (95 % CIs do not overlap)"
                if _separated(summary, a, b, metric)
                else "not significant (95 % CIs overlap)"
            )
            lines.append(
                f"**{m.title}**: learned gains {_fmt_ci(summary, a, metric)} ({a}) against {family_of[b]} "
                f"{_fmt_ci(summary, b, metric)} ({b}): {relation}, {significance}."
            )
    if ranked:
        best = ranked[0]
        lines.append(
            f"Best on the trade-off (highest success, then lowest peak force): **{best}** ({family_of[best]})."
        )
    return lines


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
    headline: list[str] | None = None,
    detail: bool = True,
) -> list[tuple[str, Any]]:
    """The report's content, in order (blocks of :func:`impedance_gym.eval.report.render.render`)."""
    labels = [c.label for c in configs]
    gains_of = {c.label: c.gains for c in configs}
    n_episodes = settings["episodes_per_configuration"]
    verdict = list(headline if headline is not None else headline_lines(summary, configs))
    verdict.append(_tally(found, gains_of).replace("In short: ", "Over all ranked metrics: "))
    blocks: list[tuple[str, Any]] = [
        ("h1", f"Evaluation on {settings['env_id']}"),
        ("verdict", verdict),
        (
            "figure",
            (
                "headline.png",
                "Left: the task's trade-off, mean success (final step) against mean per-episode peak contact "
                "force, 95 % bootstrap CIs on both. Right: the learned gain schedule (K*, translational mean) "
                "and the contact force over the learned agent's median-return episode, beside the best "
                "fixed-gain configuration on the same episode.",
            ),
        ),
        (
            "p",
            f"{len(configs)} configurations, {settings['episodes_per_seed']} episodes per evaluation seed, seeds "
            f"{settings['seeds']}: n = {n_episodes} episodes per configuration (the same episodes for every "
            f"configuration; episode i of seed s is reset with seed 1000 s + i). Wall time {settings['seconds']} s.",
        ),
        ("h2", "Who wins"),
        ("p", SIGNIFICANCE_RULE),
        ("ul", [v.sentence for v in found]),
    ]
    for title, frame in _summary_tables(summary, labels).items():
        blocks += [("h2", f"{title}: means with 95 % bootstrap CIs"), ("table", frame)]
    blocks += [
        ("h2", "Configurations"),
        (
            "table",
            pd.DataFrame(
                {
                    "family": [c.family for c in configs],
                    "gains": [c.gains for c in configs],
                    "fixed K* (N/m)": ["-" if c.fixed_K is None else f"{c.fixed_K:g}" for c in configs],
                    "source": [settings.get("models", {}).get(c.label, c.source) for c in configs],
                },
                index=pd.Index(labels, name="configuration"),
            ),
        ),
        (
            "p",
            "Fixed levels: medium is the env's default fixed K*, low a third of it, high three times it (clipped to "
            "the gain bounds). An agent at a fixed level keeps its trajectory; its damping ratio and M* are held "
            "at the env's default fixed values. Scripted baselines run in a gains='fixed' env at that K*. "
            "Agent sources are shipped names (policies/pretrained/) or run folders.",
        ),
    ]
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
        blocks.append(("table", grid.rename(columns={"mean": f"mean {search['metric']}", "n": "n (episodes)"})))
    blocks += [
        ("h2", "IQM (interquartile mean, 95 % bootstrap CIs)"),
        ("table", _iqm_table(summary, labels)),
        ("h2", f"Probability of improvement of {reference}"),
        (
            "p",
            "P(a random episode of the reference is better than one of the other configuration), in the metric's "
            "better direction; ties count one half. 0.5 means no difference. 95 % bootstrap CIs.",
        ),
    ]
    if not improvement.empty:
        blocks.append(("table", _poi_table(improvement)))
    blocks += [
        ("h2", "More plots"),
        ("figure", ("bars.png", "The best configuration of each family (by success, then peak force).")),
    ]
    if detail:
        blocks.append(("figure", ("bars_detail.png", "Every configuration, grouped by family.")))
    blocks += [
        ("figure", ("profiles.png", "Stiffness and contact force over the first episode, one line per family.")),
        ("figure", ("stiffness_vs_contact.png", "K* against contact force at every step (learned gains).")),
        (
            "p",
            "Robustness sweeps (model error, F/T noise and delay, hole-pose error) run only with --sweep. "
            + ", ".join(sorted(DESCRIPTIVE))
            + " describe the gains and are not ranked.",
        ),
    ]
    return blocks
