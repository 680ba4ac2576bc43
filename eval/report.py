"""``impedance-gym eval``: run the configurations, summarise them, then write the metrics, the plots and the reports.

The stages: run (:mod:`impedance_gym.eval.run`, the configurations of
:mod:`impedance_gym.eval.compare`), summarise (:mod:`impedance_gym.eval.statistics`),
content (:func:`report_blocks`, here) and render (:mod:`impedance_gym.eval.render`).
:func:`run_eval` chains them. A run directory holds:

* ``metrics.csv``: one row per episode and configuration (every metric of
  :data:`~impedance_gym.eval.metrics.METRICS`, units there);
* ``summary.csv``: per configuration and metric, n, mean with its 95 %
  bootstrap CI, IQM with its CI;
* ``results.json``: the run's settings (with the time each stage took), configurations, summary,
  probability of improvement, verdicts and first-episode profiles;
* ``headline.png`` (the trade-off: success against peak contact force, and the learned gain schedule beside
  the best fixed gain), ``bars.png`` (each family's best), ``bars_detail.png`` (every configuration; only
  when a family has several),
  ``profiles.png``, ``stiffness_vs_contact.png``;
* ``report.md`` and ``report.html``: a short verdict, the headline figure, then tables and who wins each metric;
* with ``--guard``: each configuration also with ``passivity="tank"`` ("<label> +tank") and a "Passivity
  guard" section (:mod:`impedance_gym.eval.guard`);
* with ``--sweep``: ``robustness.csv``, ``robustness.json``, ``robustness_<sweep>.png`` and a "Robustness"
  section (:mod:`impedance_gym.eval.robustness`); with ``--video N``: ``videos/*.mp4``
  (:mod:`impedance_gym.eval.video`).

Existing output is never overwritten silently: :func:`check_output` refuses a directory that already holds
a run unless ``overwrite``.
"""

from __future__ import annotations

import json
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import pandas as pd

from . import plots
from .compare import Configuration, build_configurations, profiles
from .metrics import DESCRIPTIVE, METRICS, TABLE_GROUPS, EpisodeRecord
from .render import render
from .run import evaluate
from .statistics import DEFAULT_REPS, Verdict, improvement_table, json_safe, summarize, verdicts

SIGNIFICANCE_RULE = (
    "A configuration wins a metric significantly when the 95 % percentile-bootstrap CI of its mean overlaps "
    "no other configuration's CI; otherwise the difference is reported as not significant. Statistics pool "
    "all evaluation seeds; n is the number of episodes with a defined value (time to success only counts "
    "successful episodes, force RMSE only episodes with contact)."
)

OUTPUT_FILES = ("results.json", "report.md", "report.html", "metrics.csv", "summary.csv")
"""Files whose presence marks a directory as holding a run (refused without ``overwrite``)."""


class OutputError(ValueError):
    """The output directory cannot be used: it holds a run already (and no overwrite), or it is not writable."""


def check_output(out: Path | str, overwrite: bool = False) -> Path:
    """``out`` as a Path, after checking it can take a run: created if missing, writable, and holding no run
    unless ``overwrite``. Nothing is written but an empty probe file, removed again.

    Raises:
        OutputError: with the reason, in one line.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"output {str(out)!r} exists and is not a directory")
    present = [name for name in OUTPUT_FILES if (out / name).exists()]
    if present and not overwrite:
        raise OutputError(f"output directory {str(out)!r} already holds a run ({present[0]}); pass --overwrite "
                          "or choose another --out")  # fmt: skip
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-probe-"):
            pass
    except OSError as error:
        raise OutputError(f"output directory {str(out)!r} is not writable: {error.strerror or error}") from None
    return out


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
    workers: int = 1,
    progress: bool | None = False,
    on_done: Callable[[str, list[EpisodeRecord]], None] | None = None,
    overwrite: bool = False,
    configs: list[Configuration] | None = None,
    notes: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Evaluate, then write the run directory ``out`` (see the module docstring); returns results.json's content.

    ``sweeps`` (names or ``NAME=TOKEN,...``, :mod:`impedance_gym.eval.robustness`) re-run the configurations over
    ``sweep_episodes`` episodes per seed at each size; ``video`` > 0 renders each configuration's first episodes.
    ``guard`` also runs every configuration with ``passivity="tank"`` (:mod:`impedance_gym.eval.guard`).
    Rollouts run in ``workers`` processes (:func:`impedance_gym.eval.run.evaluate`; ``progress`` and
    ``on_done`` are passed on). ``configs`` (with ``notes``) replaces the configurations built from
    ``agents``, ``baseline``, ``levels`` and ``grid``.

    Raises:
        ValueError: ``episodes`` < 1, a bad sweep or count, an agent of another env, nothing to evaluate.
        OutputError: ``out`` holds a run (without ``overwrite``) or is not writable; raised before any rollout.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    chosen_sweeps = _check_extras(env_id, sweeps, sweep_episodes, video)
    if guard:
        from . import guard as passivity_guard

        passivity_guard.check_guard(env_id)
    out = check_output(out, overwrite)
    timers: dict[str, float] = {}
    started = time.perf_counter()
    if configs is None:
        configs, base_kwargs, notes = build_configurations(
            env_id, agents, baseline, levels, grid, grid_seeds, grid_episodes, grid_metric, eval_seeds=seeds,
            workers=workers,
        )  # fmt: skip
    else:
        base_kwargs, notes = {}, notes or {"models": {}, "grid_search": {}}
    if guard:
        configs = configs + passivity_guard.guard_configurations(configs)
    timers["configurations"] = time.perf_counter() - started

    tick = time.perf_counter()
    table, records = evaluate(configs, seeds, episodes, workers=workers, progress=progress, on_done=on_done)
    timers["rollouts"] = time.perf_counter() - tick

    tick = time.perf_counter()
    labels = [c.label for c in configs]
    gains_of = {c.label: c.gains for c in configs}
    family_of = {c.label: c.family for c in configs}
    summary = summarize(table, reps)
    reference = next((c.label for c in configs if c.gains == "learned"), labels[0])
    improvement = improvement_table(table, reference, reps) if len(labels) > 1 else pd.DataFrame()
    found = verdicts(summary, gains_of)
    timers["statistics"] = time.perf_counter() - tick

    tick = time.perf_counter()
    table.to_csv(out / "metrics.csv", index=False)
    summary.to_csv(out / "summary.csv", index=False)
    plots.headline(summary, records, family_of, out / "headline.png", env_name=env_id)
    plots.bars(summary, family_of, out / "bars.png")
    detail = len(set(family_of.values())) < len(family_of)  # else bars.png already shows every configuration
    if detail:
        plots.bars_detail(summary, family_of, out / "bars_detail.png")
    plots.episode_profiles(summary, records, family_of, out / "profiles.png")
    plots.stiffness_vs_contact(records, family_of, out / "stiffness_vs_contact.png")
    timers["plots"] = time.perf_counter() - tick

    settings = {
        "env_id": env_id,
        "episodes_per_seed": episodes,
        "seeds": list(seeds),
        "episodes_per_configuration": episodes * len(seeds),
        "bootstrap_reps": reps,
        "workers": workers,
        "base_env_kwargs": base_kwargs,
        "seconds": round(time.perf_counter() - started, 1),
        "models": notes["models"],
        "grid_search": notes["grid_search"],
    }
    results = {
        "settings": settings,
        "significance_rule": SIGNIFICANCE_RULE,
        "configurations": [asdict(c) | {"gains": c.gains, "family": c.family} for c in configs],
        "summary": summary.to_dict(orient="records"),
        "probability_of_improvement": improvement.to_dict(orient="records"),
        "verdicts": [asdict(v) for v in found],
        "headline": headline_lines(summary, configs),
        "profiles": profiles(records),
        "episodes": table.to_dict(orient="records"),
    }
    extra_blocks = _robustness_and_videos(out, configs, chosen_sweeps, seeds, episodes, sweep_episodes, video,
                                          reps, results)  # fmt: skip
    if guard:
        extra_blocks = passivity_guard.guard_section(table, records, configs, reps, results) + extra_blocks
    tick = time.perf_counter()
    markdown, page = render(
        report_blocks(settings, configs, summary, improvement, reference, found, results["headline"], detail)
        + extra_blocks,
        title=f"impedance-gym: {env_id}",
    )
    (out / "report.md").write_text(markdown)
    (out / "report.html").write_text(page)
    timers["report"] = time.perf_counter() - tick
    settings["stage_seconds"] = {k: round(v, 3) for k, v in timers.items()}
    (out / "results.json").write_text(json.dumps(json_safe(results), indent=1, default=str))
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
    from .plots import HEADLINE_METRICS, headline_rank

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
    """The report's content, in order (blocks of :func:`impedance_gym.eval.render.render`)."""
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


def stage_share(results: dict[str, Any], total_seconds: float) -> dict[str, float]:
    """Seconds per stage of a run (``results["settings"]["stage_seconds"]``) and the start-up before it
    (``total_seconds`` minus the stages), for the demo's timing line."""
    stages = dict(results["settings"].get("stage_seconds", {}))
    stages["start-up and the rest"] = max(0.0, total_seconds - sum(stages.values()))
    return stages
