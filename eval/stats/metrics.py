"""Per-episode metrics of an impedance-control rollout, and the one registry of them (:data:`METRICS`).

Every metric is a pure function of one :class:`EpisodeRecord` (the record the
rollout loop :func:`impedance_gym.policies.rollout` produces, one row per
policy step, ``dt = 1 / control_freq``). The contact force of a step is the
env's ``info["peak_contact_force"]``, the peak over the physics steps of that
policy step (every env reports it). Success is ``info["is_success"]``
at the episode's final step.

Adding a metric: :func:`register` a :class:`Metric` (name, unit, better
direction, table group, function of a record). The tables, verdicts,
probability of improvement and (with ``sweep`` > 0) the robustness sweeps
pick it up from :data:`METRICS`; nothing else lists metrics.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ...policies.rollout import EpisodeRecord, contact_force, record_from_infos

__all__ = [
    "CONTACT_THRESHOLD",
    "DESCRIPTIVE",
    "METRICS",
    "EpisodeRecord",
    "Metric",
    "contact_force",
    "episode_metrics",
    "record_from_infos",
    "register",
]

CONTACT_THRESHOLD = 1.0
"""N: a step is "in contact" when the contact force exceeds this (robosuite's threshold, as in Wipe-v0)."""


def episode_return(record: EpisodeRecord) -> float:
    """Undiscounted sum of the step rewards."""
    return float(record.rewards.sum())


def success(record: EpisodeRecord) -> float:
    """1.0 if ``info["is_success"]`` held at the episode's final step (SB3's convention), else 0.0."""
    return float(record.is_success)


def time_to_success(record: EpisodeRecord) -> float:
    """Time from reset to the end of the first successful step, s (``(t + 1) * dt``); NaN if never."""
    hits = np.flatnonzero(record.success)
    return float((hits[0] + 1) * record.dt) if hits.size else float("nan")


def peak_force(record: EpisodeRecord) -> float:
    """Largest per-step peak contact force over the episode, N."""
    return float(record.force.max())


def mean_force(record: EpisodeRecord) -> float:
    """Contact force averaged over all steps (0 out of contact), N."""
    return float(record.force.mean())


def _contact_mask(record: EpisodeRecord) -> np.ndarray:
    return record.in_contact if record.in_contact is not None else record.force > CONTACT_THRESHOLD


def mean_contact_force(record: EpisodeRecord) -> float:
    """Mean contact force over the steps in contact (force > CONTACT_THRESHOLD or ``in_contact``), N; NaN if none."""
    mask = _contact_mask(record)
    return float(record.force[mask].mean()) if mask.any() else float("nan")


def over_limit_steps(record: EpisodeRecord) -> float:
    """Number of steps whose contact force exceeds the task's force limit (strictly)."""
    return float(np.count_nonzero(record.force > record.force_limit))


def over_limit_impulse(record: EpisodeRecord) -> float:
    """Impulse of the force above the limit, ``sum max(0, F - limit) * dt``, N·s (0 without a limit)."""
    if not np.isfinite(record.force_limit):
        return 0.0
    return float(np.clip(record.force - record.force_limit, 0.0, None).sum() * record.dt)


def force_rmse(record: EpisodeRecord) -> float:
    """Root mean square of ``force_error`` over the steps in contact, N; NaN without force_error or contact."""
    if record.force_error is None:
        return float("nan")
    mask = _contact_mask(record)
    return float(np.sqrt(np.mean(record.force_error[mask] ** 2))) if mask.any() else float("nan")


def energy(record: EpisodeRecord) -> float:
    """``sum |tau_cmd · qd| * dt``, J: actuator energy, rectangle rule at policy steps; NaN without qd."""
    return float(record.power.sum() * record.dt) if record.power is not None else float("nan")


def rms_jerk(record: EpisodeRecord) -> float:
    """RMS norm of the third finite difference of the position over dt³, m/s³; NaN with fewer than 4 steps."""
    if record.position is None or record.steps < 4:
        return float("nan")
    jerk = np.diff(record.position, n=3, axis=0) / record.dt**3
    return float(np.sqrt(np.mean(np.sum(jerk**2, axis=1))))


def stiffness_profile(record: EpisodeRecord) -> np.ndarray:
    """(T,) K* averaged over the translational axes (the first min(3, d) axes), N/m; NaN if not recorded."""
    if record.stiffness is None:
        return np.full(record.steps, np.nan)
    return record.stiffness[:, : min(3, record.stiffness.shape[1])].mean(axis=1)


def mean_stiffness(record: EpisodeRecord) -> float:
    """Mean of :func:`stiffness_profile` over the episode, N/m (NaN if not recorded)."""
    return float(np.mean(stiffness_profile(record)))


def stiffness_std(record: EpisodeRecord) -> float:
    """Standard deviation of :func:`stiffness_profile` over the episode, N/m (NaN if not recorded)."""
    return float(np.std(stiffness_profile(record)))


@dataclass(frozen=True)
class Metric:
    """One per-episode metric.

    Attributes:
        name: its key in tables, CSV columns and JSON.
        unit: its unit as printed (``"-"`` for none).
        better: ``"higher"``, ``"lower"`` or ``""`` (descriptive: reported, never ranked).
        group: the report table it goes in (:data:`TABLE_GROUPS` order).
        compute: the record -> value function (NaN where undefined).
        sweep: > 0 to be summarised in robustness sweeps; "holds up best" compares worst cases in
            increasing ``sweep`` order.
    """

    name: str
    unit: str
    better: str
    group: str
    compute: Callable[[EpisodeRecord], float]
    sweep: int = 0

    def __post_init__(self) -> None:
        if self.better not in ("higher", "lower", ""):
            raise ValueError(f"metric {self.name!r}: better must be 'higher', 'lower' or '', got {self.better!r}")
        if self.group not in TABLE_GROUPS:
            raise ValueError(f"metric {self.name!r}: group must be one of {TABLE_GROUPS}, got {self.group!r}")

    @property
    def ranked(self) -> bool:
        """It has a better direction (verdicts, probability of improvement)."""
        return bool(self.better)

    @property
    def higher_is_better(self) -> bool:
        return self.better == "higher"

    @property
    def title(self) -> str:
        """``name (unit)``, for table headers and axes."""
        return f"{self.name} ({self.unit})"

    def worst(self, means: np.ndarray) -> float:
        """The worst of ``means`` in this metric's direction (NaNs skipped; the direction's -inf/inf if none)."""
        finite = np.asarray(means, dtype=float)
        finite = finite[np.isfinite(finite)]
        if not finite.size:
            return -np.inf if self.better != "lower" else np.inf
        return float(finite.max() if self.better == "lower" else finite.min())

    def key(self, value: float) -> float:
        """``value`` signed so that larger is better (for sorting)."""
        return -value if self.better == "lower" else value


TABLE_GROUPS = ("Task", "Contact force", "Effort, smoothness and gains")
"""Report table groups, in order."""

METRICS: dict[str, Metric] = {}
"""Metric name -> :class:`Metric`, in registration (= table) order."""


def register(metric: Metric) -> Metric:
    """Add ``metric`` to :data:`METRICS` and return it.

    Raises:
        ValueError: a metric of that name is already registered.
    """
    if metric.name in METRICS:
        raise ValueError(f"metric {metric.name!r} is already registered")
    METRICS[metric.name] = metric
    return metric


for _metric in (
    Metric("success", "fraction", "higher", "Task", success, sweep=1),
    Metric("return", "-", "higher", "Task", episode_return, sweep=3),
    Metric("time_to_success", "s", "lower", "Task", time_to_success),
    Metric("peak_force", "N", "lower", "Contact force", peak_force, sweep=2),
    Metric("mean_force", "N", "", "Contact force", mean_force),
    Metric("mean_contact_force", "N", "", "Contact force", mean_contact_force),
    Metric("over_limit_steps", "steps", "lower", "Contact force", over_limit_steps),
    Metric("over_limit_impulse", "N·s", "lower", "Contact force", over_limit_impulse),
    Metric("force_rmse", "N", "lower", "Contact force", force_rmse),
    Metric("energy", "J", "lower", "Effort, smoothness and gains", energy),
    Metric("rms_jerk", "m/s³", "lower", "Effort, smoothness and gains", rms_jerk),
    Metric("mean_stiffness", "N/m", "", "Effort, smoothness and gains", mean_stiffness),
    Metric("stiffness_std", "N/m", "", "Effort, smoothness and gains", stiffness_std),
):
    register(_metric)

DESCRIPTIVE = frozenset(name for name, metric in METRICS.items() if not metric.ranked)
"""Metrics reported but never ranked: no better direction (the tasks want a force in a band, not a small one)."""


def ranked() -> list[Metric]:
    """The registered metrics with a better direction, in order."""
    return [metric for metric in METRICS.values() if metric.ranked]


def sweep_metrics() -> list[Metric]:
    """The metrics summarised in robustness sweeps, in their "holds up best" order."""
    return sorted((m for m in METRICS.values() if m.sweep), key=lambda m: m.sweep)


def episode_metrics(record: EpisodeRecord) -> dict[str, float]:
    """Every metric of :data:`METRICS` for one episode, as floats (NaN where undefined)."""
    return {name: float(metric.compute(record)) for name, metric in METRICS.items()}
