"""Plots of an evaluation run (matplotlib, Agg backend), grouped by configuration family.

* :func:`headline`: the task's trade-off, mean success against mean peak
  contact force with 95 % bootstrap CIs on both axes, one marker per
  configuration, coloured by family; beside it the learned gain schedule and
  the contact force over a representative episode, next to the best
  fixed-gain configuration on the same episode.
* :func:`bars`: a few metrics, the best configuration of each family (at most
  one bar per family, so at most 4 per panel); :func:`bars_detail`: every
  configuration, horizontal bars with readable labels.
* :func:`episode_profiles`: stiffness and contact force over one episode, one
  line per family.
* :func:`stiffness_vs_contact`: K* against the contact force at every step of
  the learned configurations.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ..configs.configuration import FAMILIES
from ..figures import pyplot
from ..stats.metrics import CONTACT_THRESHOLD, METRICS, EpisodeRecord, stiffness_profile

BAR_METRICS = ("success", "peak_force", "over_limit_impulse", "return")
FAMILY_COLORS = {"learned": "C0", "learned, gains held": "C9", "fixed-gain agent": "C1", "scripted": "C2"}
FAMILY_MARKERS = {"learned": "o", "learned, gains held": "D", "fixed-gain agent": "s", "scripted": "^"}
HEADLINE_METRICS = ("success", "peak_force")
"""How the headline ranks configurations: mean success first, then mean peak force."""


def _log_plain(ax) -> None:
    """A log y axis with plain numbers (200, 500, not 2x10^2)."""
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(ScalarFormatter())
    ax.yaxis.set_minor_formatter(NullFormatter())


def _row(summary: pd.DataFrame, label: str, metric: str) -> pd.Series | None:
    rows = summary[(summary["label"] == label) & (summary["metric"] == metric)]
    return None if rows.empty else rows.iloc[0]


def headline_rank(summary: pd.DataFrame, labels: Sequence[str]) -> list[str]:
    """``labels`` best first by the headline: highest mean success, then lowest mean peak force (NaN last)."""

    def key(label: str) -> tuple[float, ...]:
        out = []
        for name in HEADLINE_METRICS:
            row = _row(summary, label, name)
            value = float(row["mean"]) if row is not None else np.nan
            out.append(-METRICS[name].key(value) if np.isfinite(value) else np.inf)
        return tuple(out)

    return sorted(labels, key=key)


def family_best(summary: pd.DataFrame, family_of: Mapping[str, str]) -> dict[str, str]:
    """family -> its best configuration by :func:`headline_rank`, in :data:`FAMILIES` order."""
    out = {}
    for family in FAMILIES:
        mine = [label for label, f in family_of.items() if f == family]
        if mine:
            out[family] = headline_rank(summary, mine)[0]
    return out


def representative_episode(records: Sequence[EpisodeRecord]) -> int:
    """Index of the episode whose return is the median one (the lower middle for an even count)."""
    returns = np.array([r.episode_return for r in records])
    order = np.argsort(returns, kind="stable")
    return int(order[(len(order) - 1) // 2])


def _short(label: str, width: int = 38) -> str:
    """``label`` without a shipped agent's ``<task>_<algo>_`` prefix, cut to ``width`` characters."""
    label = re.sub(r"^[a-z0-9]+_(sac|ppo|td3)_", "", label)
    return label if len(label) <= width else label[: width - 1] + "…"


def headline(
    summary: pd.DataFrame,
    records: Mapping[str, Sequence[EpisodeRecord]],
    family_of: Mapping[str, str],
    path: Path,
) -> Path:
    """The headline figure (see the module docstring); returns ``path``."""
    plt = pyplot()
    fig = plt.figure(figsize=(12.5, 4.8))
    grid = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.15), hspace=0.12, wspace=0.28)
    ax = fig.add_subplot(grid[:, 0])
    per_label = len(family_of) <= 8  # few configurations: each in the legend; many: one entry per family
    seen = set()
    for label, family in family_of.items():
        success, force = _row(summary, label, "success"), _row(summary, label, "peak_force")
        if success is None or force is None or not (np.isfinite(success["mean"]) and np.isfinite(force["mean"])):
            continue
        x, y = float(force["mean"]), float(success["mean"])
        xerr = [[x - float(force["mean_low"])], [float(force["mean_high"]) - x]]
        yerr = [[y - float(success["mean_low"])], [float(success["mean_high"]) - y]]
        shown = label[len(family) + 1 :] if label.startswith(family + " ") else label
        name = f"{family}: {_short(shown, 34)}" if per_label else (family if family not in seen else None)
        ax.errorbar(x, y, xerr=xerr, yerr=yerr, fmt=FAMILY_MARKERS[family], ms=9, capsize=4,
                    color=FAMILY_COLORS[family], label=name)  # fmt: skip
        seen.add(family)
    limit = next((r[0].force_limit for r in records.values() if r), np.inf)
    if np.isfinite(limit):
        ax.axvline(limit, color="k", lw=0.8, ls=":", label=f"force limit {limit:g} N")
    ax.set_xlabel("mean peak contact force per episode, N (lower is better)")
    ax.set_ylabel("success rate (final step), fraction")
    ax.set_ylim(-0.05, 1.12)
    ax.set_xlim(left=0)
    n = int(summary.loc[summary["metric"] == "success", "n"].max())
    ax.set_title(f"success against peak force (means, 95 % CIs, n = {n})", fontsize=10)
    ax.legend(fontsize=7.5, loc="center right", framealpha=0.9)
    ax.grid(alpha=0.3)

    top, bottom = fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    learned = [label for label, f in family_of.items() if f == "learned" and records.get(label)]
    fixed = [label for label, f in family_of.items() if f != "learned" and records.get(label)]
    best_fixed = headline_rank(summary, fixed)[0] if fixed else None
    if learned:
        label = headline_rank(summary, learned)[0]
        index = representative_episode(records[label])
        record = records[label][index]
        shown = [(label, record, "learned")]
        if best_fixed is not None:
            match = [r for r in records[best_fixed] if (r.seed, r.episode) == (record.seed, record.episode)]
            if match:
                shown.append((best_fixed, match[0], family_of[best_fixed]))
        for name, rec, family in shown:
            t = np.arange(1, rec.steps + 1) * rec.dt
            shown = name[len(family) + 1 :] if name.startswith(family + " ") else name
            top.plot(t, stiffness_profile(rec), color=FAMILY_COLORS[family], label=f"{family}: {_short(shown, 40)}")
            bottom.plot(t, rec.force, color=FAMILY_COLORS[family])
        if np.isfinite(limit):
            bottom.axhline(limit, color="k", lw=0.8, ls=":")
        top.set_title(
            f"gain schedule over a representative episode (seed {record.seed}, episode {record.episode}: "
            "median return)",
            fontsize=10,
            pad=22,
        )
        top.legend(fontsize=7.5, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2, frameon=False,
                   borderaxespad=0.2)  # fmt: skip
    else:
        top.text(0.5, 0.5, "no learned-gain configuration", ha="center", va="center", transform=top.transAxes)
    top.set_ylabel("K* (transl. mean), N/m")
    _log_plain(top)
    bottom.set_ylabel("peak contact force, N")
    bottom.set_xlabel("time, s")
    top.tick_params(labelbottom=False)
    for a in (top, bottom):
        a.grid(alpha=0.3)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _bar_panels(
    summary: pd.DataFrame, labels: Sequence[str], family_of: Mapping[str, str], metrics: Sequence[str], path: Path,
    title: str,
) -> Path:  # fmt: skip
    plt = pyplot()
    metrics = [m for m in metrics if (summary["metric"] == m).any()]
    height = max(2.6, 0.32 * len(labels) + 1.2)
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.4 * len(metrics) + 2.6, height), squeeze=False, sharey=True)
    y = np.arange(len(labels))[::-1]
    for ax, name in zip(axes[0], metrics, strict=True):
        for yi, label in zip(y, labels, strict=True):
            row = _row(summary, label, name)
            if row is None or not np.isfinite(row["mean"]):
                continue
            mean = float(row["mean"])
            err = [[mean - float(row["mean_low"])], [float(row["mean_high"]) - mean]]
            ax.barh(yi, mean, xerr=err, color=FAMILY_COLORS[family_of[label]], alpha=0.85, capsize=3, height=0.7)
        ax.set_title(METRICS[name].title, fontsize=9)
        ax.grid(axis="x", alpha=0.3)
    n = summary.groupby("label")["n"].max()
    axes[0][0].set_yticks(y, [f"{_short(label)} (n={int(n.get(label, 0))})" for label in labels], fontsize=8)
    handles = [plt.Rectangle((0, 0), 1, 1, color=FAMILY_COLORS[f]) for f in FAMILIES if f in family_of.values()]
    fig.legend(handles, [f for f in FAMILIES if f in family_of.values()], loc="upper right", fontsize=8, ncol=4)
    fig.suptitle(title, fontsize=10, x=0.01, ha="left")
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def bars(summary: pd.DataFrame, family_of: Mapping[str, str], path: Path, metrics: Sequence[str] = BAR_METRICS) -> Path:
    """Means with 95 % bootstrap CIs of the best configuration of each family (:func:`family_best`)."""
    best = family_best(summary, family_of)
    return _bar_panels(summary, list(best.values()), family_of, metrics, path,
                       "best configuration of each family: means with 95 % bootstrap CIs")  # fmt: skip


def bars_detail(
    summary: pd.DataFrame, family_of: Mapping[str, str], path: Path, metrics: Sequence[str] = BAR_METRICS
) -> Path:
    """Means with 95 % bootstrap CIs of every configuration, grouped by family."""
    labels = sorted(family_of, key=lambda label: FAMILIES.index(family_of[label]))
    return _bar_panels(summary, labels, family_of, metrics, path, "every configuration: means with 95 % bootstrap CIs")


def episode_profiles(
    summary: pd.DataFrame, records: Mapping[str, Sequence[EpisodeRecord]], family_of: Mapping[str, str], path: Path
) -> Path:
    """Stiffness and contact force over the first episode of the best configuration of each family."""
    plt = pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5.8), sharex=True)
    limit = np.inf
    for family, label in family_best(summary, family_of).items():
        record = records[label][0]
        limit = record.force_limit
        t = np.arange(1, record.steps + 1) * record.dt
        top.plot(t, stiffness_profile(record), color=FAMILY_COLORS[family], label=f"{family}: {_short(label, 40)}")
        bottom.plot(t, record.force, color=FAMILY_COLORS[family])
    if np.isfinite(limit):
        bottom.axhline(limit, color="k", lw=0.8, ls=":", label="force limit")
        bottom.legend(fontsize=7, loc="upper right")
    top.set_ylabel("K* (transl. mean), N/m")
    _log_plain(top)
    bottom.set_ylabel("peak contact force, N")
    bottom.set_xlabel("time, s")
    top.set_title("first episode of each family's best configuration", fontsize=10)
    top.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def stiffness_vs_contact(
    records: Mapping[str, Sequence[EpisodeRecord]], family_of: Mapping[str, str], path: Path, limit: int = 6
) -> Path:
    """K* against the contact force at every step of every episode, for up to ``limit`` learned configurations.

    Out-of-contact steps (force <= CONTACT_THRESHOLD) are drawn at the threshold's left, on a symlog axis.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    learned = [label for label in records if family_of.get(label) == "learned"] or list(records)
    for i, label in enumerate(learned[:limit]):
        force = np.concatenate([r.force for r in records[label]])
        stiffness = np.concatenate([stiffness_profile(r) for r in records[label]])
        ax.scatter(force, stiffness, s=4, alpha=0.3, color=f"C{i % 10}", label=_short(label, 44))
    ax.axvline(CONTACT_THRESHOLD, color="k", lw=0.8, ls=":", label=f"contact threshold {CONTACT_THRESHOLD:g} N")
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_xlim(left=0.0)  # forces are magnitudes: no negative decades
    ax.set_yscale("log")
    ax.set_xlabel("peak contact force, N")
    ax.set_ylabel("K* (translational mean), N/m")
    ax.set_title("stiffness against contact state (every step)", fontsize=10)
    ax.legend(fontsize=7, markerscale=3)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
