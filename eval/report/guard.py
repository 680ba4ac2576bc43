"""``impedance-gym eval --guard``: every configuration again with the passivity guard on (``passivity="tank"``).

The guard is the energy tank of :mod:`impedance_gym.control.passivity`: it
pays for each gain change from the energy the damper dissipated and scales
back changes it cannot pay for. :func:`guard_configurations` makes, for each
configuration, a copy labelled ``"<label> +tank"`` whose ``env_kwargs`` add
``passivity="tank"`` (for an agent they update the kwargs it was trained
with, :func:`impedance_gym.eval.configs.configuration.build`). Both run on the same
episodes, so :func:`guard_comparison` compares them pairwise: success, peak
force and energy, each guard off against on, with the 95 % bootstrap CIs of
:mod:`impedance_gym.eval.stats.statistics` and the paired difference (on - off,
matched by seed and episode) with its own bootstrap CI. Because the
episodes are paired, a change is called significant when the paired
difference's CI excludes zero *and* the difference is at least
:data:`MIN_RELATIVE_EFFECT` of the unguarded mean (a 0.002 N change in a
77 N peak is real but means nothing). The unpaired rule (the two means' CIs
do not overlap) misses consistent changes that episode-to-episode spread hides.
"""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any

import numpy as np
import pandas as pd

from ..configs.configuration import Configuration
from ..stats.metrics import METRICS, EpisodeRecord
from ..stats.statistics import DEFAULT_REPS, bootstrap_mean_ci

GUARD_SUFFIX = " +tank"
"""Appended to a configuration's label for its guarded copy."""

GUARD_KWARGS: dict[str, Any] = {"passivity": "tank"}
"""The env kwargs that turn the guard on (the tank's capacity stays the env's default, 0.5 J)."""

GUARD_METRICS = ("success", "peak_force", "energy")
"""Metrics the guard section compares."""


MIN_RELATIVE_EFFECT = 0.01
"""Smallest change, as a fraction of the unguarded mean's magnitude, that the guard comparison calls significant."""


def guard_problem(env_id: str) -> str:
    """Why ``env_id`` cannot run with the guard ("" when it can): its env must take a ``passivity`` argument."""
    import gymnasium as gym

    from ...envs import register_envs

    register_envs()

    try:
        spec = gym.spec(env_id)
    except gym.error.Error as error:
        return str(error)
    entry = spec.entry_point
    if isinstance(entry, str):
        module, _, name = entry.partition(":")
        entry = getattr(__import__(module, fromlist=[name]), name)
    if "passivity" not in inspect.signature(entry).parameters:
        return f"--guard needs an env with a passivity option (an arm env); {env_id} has none"
    return ""


def guard_configurations(configs: list[Configuration]) -> list[Configuration]:
    """For each configuration, its copy with the guard on: label ``"<label> +tank"``, ``passivity="tank"`` added
    to ``env_kwargs`` (a configuration that already sets ``passivity`` keeps its other kwargs)."""
    out = []
    for config in configs:
        kwargs = {**dict(config.env_kwargs), **GUARD_KWARGS}
        out.append(
            dataclasses.replace(config, label=config.label + GUARD_SUFFIX, env_kwargs=tuple(sorted(kwargs.items())))
        )
    return out


def _paired(table: pd.DataFrame, off: str, on: str, metric: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    keys = ["seed", "episode"]
    a = table.loc[table["label"] == off, [*keys, metric]]
    b = table.loc[table["label"] == on, [*keys, metric]]
    both = a.merge(b, on=keys, suffixes=("_off", "_on"))
    values_off = a[metric].to_numpy(dtype=float)
    values_on = b[metric].to_numpy(dtype=float)
    return values_off, values_on, (both[f"{metric}_on"] - both[f"{metric}_off"]).to_numpy(dtype=float)


def _tank_stats(records: list[EpisodeRecord]) -> tuple[np.ndarray, np.ndarray]:
    """Per episode: the tank's energy at the end (J) and whether it ran empty (it then scaled a change back)."""
    final, empty = [], []
    for record in records:
        energy = np.asarray(record.extras.get("tank_energy", [np.nan]), dtype=float)
        final.append(energy[-1])
        empty.append(float(np.nanmin(energy) <= 0.0) if np.isfinite(energy).any() else np.nan)
    return np.array(final), np.array(empty)


def guard_comparison(
    table: pd.DataFrame,
    records: dict[str, list[EpisodeRecord]],
    configs: list[Configuration],
    reps: int = DEFAULT_REPS,
) -> dict[str, Any]:
    """Guard off against on for every configuration that has its ``+tank`` copy in ``table`` (one row per episode,
    :func:`impedance_gym.eval.records.run.evaluate`).

    Returns ``{"rows": [...], "tank": [...], "sentences": [...], "summary": str}``: one row per configuration and
    metric of :data:`GUARD_METRICS` (means, CIs and n off and on, the paired difference on - off with its CI,
    ``significant``), the tank's final energy and the fraction of episodes it ran empty, and the verdicts.
    """
    labels = set(table["label"])
    rows, tank, sentences = [], [], []
    for config in configs:
        off, on = config.label, config.label + GUARD_SUFFIX
        if config.label.endswith(GUARD_SUFFIX) or off not in labels or on not in labels:
            continue
        changed = []
        for metric in GUARD_METRICS:
            values_off, values_on, difference = _paired(table, off, on, metric)
            m_off, lo_off, hi_off, n_off = bootstrap_mean_ci(values_off, reps)
            m_on, lo_on, hi_on, n_on = bootstrap_mean_ci(values_on, reps)
            d, d_lo, d_hi, n_d = bootstrap_mean_ci(difference, reps)
            significant = bool(n_d and (d_lo > 0 or d_hi < 0) and abs(d) >= MIN_RELATIVE_EFFECT * abs(m_off))
            rows.append(
                dict(configuration=off, metric=metric, unit=METRICS[metric].unit, off=m_off, off_low=lo_off,
                     off_high=hi_off, n_off=n_off, on=m_on, on_low=lo_on, on_high=hi_on, n_on=n_on, difference=d,
                     difference_low=d_lo, difference_high=d_hi, n_pairs=n_d, significant=significant)
            )  # fmt: skip
            if significant:
                better = (m_on > m_off) == METRICS[metric].higher_is_better
                changed.append(f"{metric} {'improves' if better else 'worsens'} ({m_off:.4g} -> {m_on:.4g})")
        final, empty = _tank_stats(records.get(on, []))
        mean_final, lo_final, hi_final, n_final = bootstrap_mean_ci(final, reps)
        tank.append(
            dict(configuration=off, final_energy=mean_final, final_low=lo_final, final_high=hi_final, n=n_final,
                 ran_empty=float(np.nanmean(empty)) if np.isfinite(empty).any() else float("nan"))
        )  # fmt: skip
        sentences.append(
            f"**{off}**: with the guard, " + ("; ".join(changed) if changed else "no significant change")
            + f" on {', '.join(GUARD_METRICS)}."
        )  # fmt: skip
    if not rows:
        summary = "No configuration ran with the guard."
    elif not any(r["significant"] for r in rows):
        summary = (
            "The passivity guard changes nothing significant: on no configuration does the paired difference "
            "(on - off) of success, peak force or energy have a CI that excludes zero and a size of at least "
            f"{MIN_RELATIVE_EFFECT:.0%} of the unguarded mean."
        )
    else:
        hit = sorted({r["configuration"] for r in rows if r["significant"]})
        summary = f"The passivity guard changes a metric significantly for: {', '.join(hit)}."
    return {"rows": rows, "tank": tank, "sentences": sentences, "summary": summary}


def _ci(mean: float, low: float, high: float, n: int) -> str:
    return "-" if not n else f"{mean:.4g} [{low:.4g}, {high:.4g}] (n={n})"


def report_blocks(guard: dict[str, Any]) -> list[tuple[str, Any]]:
    """The "Passivity guard" section (blocks for :func:`impedance_gym.eval.report.render.render`)."""
    blocks: list[tuple[str, Any]] = [
        ("h2", "Passivity guard"),
        (
            "p",
            "Every configuration ran a second time with the energy tank on (passivity='tank', labelled '+tank'), "
            "on the same episodes. Means with 95 % bootstrap CIs; the paired difference is on - off per episode "
            "(matched by seed and episode) with its bootstrap CI. A change is significant when that paired CI "
            f"excludes zero and the change is at least {MIN_RELATIVE_EFFECT:.0%} of the unguarded mean.",
        ),
        ("p", f"**{guard['summary']}**"),
    ]
    if guard["rows"]:
        rows = guard["rows"]
        frame = pd.DataFrame(
            {
                "metric": [f"{r['metric']} ({r['unit']})" for r in rows],
                "guard off": [_ci(r["off"], r["off_low"], r["off_high"], r["n_off"]) for r in rows],
                "guard on (+tank)": [_ci(r["on"], r["on_low"], r["on_high"], r["n_on"]) for r in rows],
                "on - off (paired)": [
                    _ci(r["difference"], r["difference_low"], r["difference_high"], r["n_pairs"]) for r in rows
                ],
                "significant": ["yes" if r["significant"] else "no" for r in rows],
            },
            index=pd.Index([r["configuration"] for r in rows], name="configuration"),
        )
        tank = pd.DataFrame(
            {
                "tank energy at the end (J)": [
                    _ci(t["final_energy"], t["final_low"], t["final_high"], t["n"]) for t in guard["tank"]
                ],
                "episodes the tank ran empty": [
                    "-" if not np.isfinite(t["ran_empty"]) else f"{t['ran_empty']:.0%}" for t in guard["tank"]
                ],
            },
            index=pd.Index([f"{t['configuration']}{GUARD_SUFFIX}" for t in guard["tank"]], name="configuration"),
        )
        blocks += [
            ("table", frame),
            ("ul", guard["sentences"]),
            (
                "p",
                "The tank (capacity 0.5 J, starting half full): its energy at the end of each episode, and how "
                "often it ran empty, i.e. scaled a gain change back. With fixed gains (and no inertia floor "
                "moving M*) no step changes a gain, so the tank only fills and the guard cannot act.",
            ),
            ("table", tank),
        ]
    return blocks


def check_guard(env_id: str) -> None:
    """Raise ValueError if ``env_id`` cannot run with the guard (see :func:`guard_problem`)."""
    problem = guard_problem(env_id)
    if problem:
        raise ValueError(problem)


def guard_section(
    table: pd.DataFrame,
    records: dict[str, list[EpisodeRecord]],
    configs: list[Configuration],
    reps: int,
    results: dict[str, Any],
) -> list[tuple[str, Any]]:
    """Compare guard off and on (:func:`guard_comparison`), store it as ``results["guard"]``; the report blocks."""
    comparison = guard_comparison(table, records, configs, reps)
    results["guard"] = comparison
    return report_blocks(comparison)
