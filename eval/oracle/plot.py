"""The oracle's own figure: the schedules' K* against the contact force."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ...policies.rollout import EpisodeRecord
from ..figures import pyplot


def gains_vs_force(
    records: Mapping[str, Sequence[EpisodeRecord]],
    schedules: Sequence[str],
    fixed: str,
    groups: Mapping[str, np.ndarray],
    path: Path,
) -> Path:
    """K* of each axis group against the contact force, first evaluation episode: over time (top, one panel per
    schedule, the best fixed K* dashed) and K* against force at every step of every evaluation episode (bottom)."""
    plt = pyplot()
    fig, axes = plt.subplots(2, len(schedules), figsize=(6.5 * len(schedules), 8), squeeze=False)
    fixed_record = records[fixed][0]
    for column, label in enumerate(schedules):
        record = records[label][0]
        top, bottom = axes[0, column], axes[1, column]
        t = np.arange(1, record.steps + 1) * record.dt
        twin = top.twinx()
        twin.plot(t, record.force, color="k", lw=1.0, alpha=0.6, label="contact force")
        twin.set_ylabel("contact force, N")
        for i, (group, axes_of) in enumerate(groups.items()):
            axis = int(axes_of[0])
            top.plot(t, record.stiffness[:, axis], color=f"C{i}", label=f"K* {group} (schedule)")
            top.axhline(fixed_record.stiffness[0, axis], color=f"C{i}", ls="--", lw=0.8, label=f"K* {group} (fixed)")
            force = np.concatenate([r.force for r in records[label]])
            stiffness = np.concatenate([r.stiffness[:, axis] for r in records[label]])
            bottom.scatter(force, stiffness, s=4, alpha=0.3, color=f"C{i}", label=f"K* {group}")
        top.set_yscale("log")
        top.set_xlabel("time, s")
        top.set_ylabel("K*, N/m (N·m/rad)")
        top.set_title(f"{label}: first evaluation episode")
        top.legend(fontsize=7, loc="upper left")
        bottom.set_xscale("symlog", linthresh=1.0)
        bottom.set_yscale("log")
        bottom.set_xlabel("contact force (true, per policy step), N")
        bottom.set_ylabel("K*, N/m (N·m/rad)")
        bottom.set_title("every step of every evaluation episode")
        bottom.legend(fontsize=7, markerscale=3)
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
