"""``impedance-gym eval``: run the configurations, summarise them, then write the metrics, the plots and the reports.

The stages: run (:mod:`impedance_gym.eval.records.run`, the configurations of
:mod:`impedance_gym.eval.configs.configuration`), summarise (:mod:`impedance_gym.eval.stats.statistics`),
content (:func:`report_blocks`, here) and render (:mod:`impedance_gym.eval.report.render`).
:func:`run_eval` chains them. A run directory holds:

* ``metrics.csv``: one row per episode and configuration (every metric of
  :data:`~impedance_gym.eval.stats.metrics.METRICS`, units there);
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
  guard" section (:mod:`impedance_gym.eval.report.guard`);
* with ``--sweep``: ``robustness.csv``, ``robustness.json``, ``robustness_<sweep>.png`` and a "Robustness"
  section (:mod:`impedance_gym.eval.robustness`); with ``--video N``: ``videos/*.mp4``
  (:mod:`impedance_gym.eval.records.video`).

Existing output is never overwritten silently: :func:`check_output` refuses a directory that already holds
a run unless ``overwrite``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import robustness
from ..configs.configuration import Configuration
from ..records.build import build_configurations
from ..records.run import evaluate
from ..records.video import check_renderable, record_videos
from ..stats.metrics import EpisodeRecord, stiffness_profile
from ..stats.statistics import DEFAULT_REPS, improvement_table, json_safe, summarize, verdicts
from . import guard as passivity_guard
from . import plots
from .content import SIGNIFICANCE_RULE, headline_lines, report_blocks
from .output import check_output
from .render import render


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
    oracle: list[str] = (),
) -> dict[str, Any]:
    """Evaluate, then write the run directory ``out`` (see the module docstring); returns results.json's content.

    ``sweeps`` (names or ``NAME=TOKEN,...``, :mod:`impedance_gym.eval.robustness`) re-run the configurations over
    ``sweep_episodes`` episodes per seed at each size; ``video`` > 0 renders each configuration's first episodes.
    ``guard`` also runs every configuration with ``passivity="tank"`` (:mod:`impedance_gym.eval.report.guard`).
    Rollouts run in ``workers`` processes (:func:`impedance_gym.eval.records.run.evaluate`; ``progress`` and
    ``on_done`` are passed on). Each ``oracle`` run directory adds its best fixed gains and best schedule.
    ``configs`` (with ``notes``) replaces the configurations built from ``agents``, ``baseline``, ``levels``,
    ``grid`` and ``oracle``.

    Raises:
        ValueError: ``episodes`` < 1, a bad sweep or count, an agent of another env, nothing to evaluate.
        OutputError: ``out`` holds a run (without ``overwrite``) or is not writable; raised before any rollout.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    chosen_sweeps = _check_extras(env_id, sweeps, sweep_episodes, video)
    if guard:
        passivity_guard.check_guard(env_id)
    out = check_output(out, overwrite)
    timers: dict[str, float] = {}
    started = time.perf_counter()
    if configs is None:
        configs, base_kwargs, notes = build_configurations(
            env_id, agents, baseline, levels, grid, grid_seeds, grid_episodes, grid_metric, eval_seeds=seeds,
            workers=workers, oracle=oracle,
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
    plots.headline(summary, records, family_of, out / "headline.png")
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
        "configurations": [c.to_dict() for c in configs],
        "summary": summary.to_dict(orient="records"),
        "probability_of_improvement": improvement.to_dict(orient="records"),
        "verdicts": [asdict(v) for v in found],
        "headline": headline_lines(summary, configs),
        "profiles": profiles(records),
        "episodes": table.to_dict(orient="records"),
    }
    extra_blocks = _robustness_and_videos(out, configs, chosen_sweeps, seeds, episodes, sweep_episodes, video,
                                          reps, results, workers)  # fmt: skip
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
    if sweeps and sweep_episodes < 1:
        raise ValueError(f"sweep episodes must be at least 1, got {sweep_episodes}")
    if video < 0:
        raise ValueError(f"video must be a non-negative number of episodes, got {video}")
    if video:
        check_renderable(env_id)
    return robustness.parse_sweeps(list(sweeps), env_id)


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
    workers: int = 1,
) -> list[tuple[str, Any]]:
    """Run the sweeps and render the videos (adding their entries to ``results``); the report blocks they add."""
    blocks: list[tuple[str, Any]] = []
    if sweeps:
        robust = robustness.write_robustness(out, configs, sweeps, seeds, sweep_episodes, reps, workers=workers)
        results["robustness"] = {"file": "robustness.json", "verdicts": [v["sentence"] for v in robust["verdicts"]]}
        blocks += robustness.report_blocks(robust, sweeps)
    if video:
        files = record_videos(configs, seeds, episodes, video, out / "videos")
        results["videos"] = [str(path.relative_to(out)) for path in files]
        blocks += [("h2", "Videos"), ("ul", results["videos"])]
    return blocks


def profiles(records: dict[str, list[EpisodeRecord]]) -> dict[str, dict[str, list[float]]]:
    """label -> {"time", "stiffness", "force"} of its first episode (s, N/m, N), for plots and JSON."""
    out = {}
    for label, runs in records.items():
        record = runs[0]
        out[label] = {
            "time": list(np.arange(1, record.steps + 1) * record.dt),
            "stiffness": [float(v) for v in stiffness_profile(record)],
            "force": [float(v) for v in record.force],
        }
    return out
