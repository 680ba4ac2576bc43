"""Plots of an evaluation run (matplotlib, Agg backend): bars with CIs, episode profiles, stiffness vs contact."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .metrics import CONTACT_THRESHOLD, METRICS, EpisodeRecord, stiffness_profile

BAR_METRICS = ("success", "peak_force", "mean_contact_force", "over_limit_impulse")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def bars(summary: pd.DataFrame, path: Path, metrics: tuple[str, ...] = BAR_METRICS) -> Path:
    """Mean of each metric per configuration with its 95 % bootstrap CI as error bars; n in the tick labels."""
    plt = _pyplot()
    metrics = tuple(m for m in metrics if (summary["metric"] == m).any())
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.2 * len(metrics), 4.2), squeeze=False)
    for ax, name in zip(axes[0], metrics, strict=True):
        rows = summary[summary["metric"] == name]
        x = np.arange(len(rows))
        mean = rows["mean"].to_numpy(dtype=float)
        err = np.abs(np.stack([mean - rows["mean_low"].to_numpy(float), rows["mean_high"].to_numpy(float) - mean]))
        ax.bar(x, np.nan_to_num(mean), yerr=np.nan_to_num(err), capsize=4, color="C0", alpha=0.8)
        ax.set_xticks(x, [f"{label}\nn={n}" for label, n in zip(rows["label"], rows["n"], strict=True)], rotation=60,
                      ha="right", fontsize=7)  # fmt: skip
        ax.set_title(f"{name} ({METRICS[name][0]})")
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("means with 95 % bootstrap CIs")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def episode_profiles(records: dict[str, list[EpisodeRecord]], gains_of: dict[str, str], path: Path) -> Path:
    """Stiffness and contact force over the first episode of each configuration (learned solid, fixed dashed)."""
    plt = _pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for i, (label, runs) in enumerate(records.items()):
        record = runs[0]
        t = np.arange(1, record.steps + 1) * record.dt
        style = "-" if gains_of.get(label) == "learned" else "--"
        top.plot(t, stiffness_profile(record), style, color=f"C{i % 10}", label=label)
        bottom.plot(t, record.force, style, color=f"C{i % 10}", label=label)
    limit = next(iter(records.values()))[0].force_limit
    if np.isfinite(limit):
        bottom.axhline(limit, color="k", lw=0.8, ls=":", label="force limit")
    top.set_ylabel("K* (translational mean), N/m")
    top.set_yscale("log")
    bottom.set_ylabel("contact force, N")
    bottom.set_xlabel("time, s")
    top.set_title("first episode (seed's episode 0): learned solid, fixed dashed")
    top.legend(fontsize=7)
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def stiffness_vs_contact(records: dict[str, list[EpisodeRecord]], gains_of: dict[str, str], path: Path) -> Path:
    """K* against the contact force at every step of every episode, for the learned-gain configurations.

    Out-of-contact steps (force <= CONTACT_THRESHOLD) are drawn at the threshold's left, on a symlog axis.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    learned = [label for label in records if gains_of.get(label) == "learned"] or list(records)
    for i, label in enumerate(learned):
        force = np.concatenate([r.force for r in records[label]])
        stiffness = np.concatenate([stiffness_profile(r) for r in records[label]])
        ax.scatter(force, stiffness, s=4, alpha=0.3, color=f"C{i % 10}", label=label)
    ax.axvline(CONTACT_THRESHOLD, color="k", lw=0.8, ls=":", label=f"contact threshold {CONTACT_THRESHOLD:g} N")
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_yscale("log")
    ax.set_xlabel("contact force, N")
    ax.set_ylabel("K* (translational mean), N/m")
    ax.set_title("stiffness against contact state (every step)")
    ax.legend(fontsize=7, markerscale=3)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
