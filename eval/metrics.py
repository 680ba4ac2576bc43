"""Per-episode metrics of an impedance-control rollout: pure functions of the recorded per-step arrays.

An :class:`EpisodeRecord` holds one episode, one row per env (policy) step,
taken from the step's ``info`` (:func:`record_from_infos` builds it). Every
metric is sampled at policy steps (``dt = 1 / control_freq``): a force spike
that starts and ends between two policy steps is seen only through
``contact_force_max`` where the env reports it (UnitMass-v0 does).

Contact force: the norm of the force part of ``info["contact_wrench"]`` (the
true wrench the robot exerts, N) on the arm envs; ``info["contact_force_max"]``
(the largest over the step), else ``info["contact_force"]`` on UnitMass-v0.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

CONTACT_THRESHOLD = 1.0
"""N: a step is "in contact" when the contact force exceeds this (robosuite's threshold, as in Wipe-v0)."""

METRICS: dict[str, tuple[str, bool]] = {
    "success": ("fraction", True),
    "return": ("-", True),
    "time_to_success": ("s", False),
    "peak_force": ("N", False),
    "mean_force": ("N", False),
    "mean_contact_force": ("N", False),
    "over_limit_steps": ("steps", False),
    "over_limit_impulse": ("N·s", False),
    "force_rmse": ("N", False),
    "energy": ("J", False),
    "rms_jerk": ("m/s³", False),
    "mean_stiffness": ("N/m", False),
    "stiffness_std": ("N/m", False),
}
"""Metric name -> (unit, higher is better); the direction is ignored for :data:`DESCRIPTIVE` ones."""

DESCRIPTIVE = frozenset({"mean_force", "mean_contact_force", "mean_stiffness", "stiffness_std"})
"""Metrics reported but never ranked: no better direction (the tasks want a force in a band, not a small one)."""


@dataclass(frozen=True)
class EpisodeRecord:
    """One episode, T policy steps (all arrays are copied to float64; row t is the state after step t).

    Attributes:
        dt: policy step, s.
        rewards: (T,) step rewards.
        force: (T,) contact force magnitude, N.
        success: (T,) ``info["is_success"]``.
        force_limit: the task's force limit, N (inf when it has none).
        position: (T, p) end-effector position (m) or UnitMass's q; for jerk.
        stiffness: (T, d) K* diagonal in force (N/m; N·m/rad for rotational or joint axes).
        power: (T,) |tau_cmd · qd|, W (None: energy is NaN).
        force_error: (T,) normal force minus its target, N (Wipe-v0; None elsewhere).
        in_contact: (T,) bool, where force_error counts (None: ``force > CONTACT_THRESHOLD``).
        extras: further per-step arrays: ``tank_energy`` (T,), J, when the env reports it (``passivity="tank"``).
    """

    dt: float
    rewards: np.ndarray
    force: np.ndarray
    success: np.ndarray
    force_limit: float = np.inf
    position: np.ndarray | None = None
    stiffness: np.ndarray | None = None
    power: np.ndarray | None = None
    force_error: np.ndarray | None = None
    in_contact: np.ndarray | None = None
    extras: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be positive and finite, got {self.dt!r}")
        n = len(np.atleast_1d(self.rewards))
        for name in ("rewards", "force", "success", "position", "stiffness", "power", "force_error", "in_contact"):
            value = getattr(self, name)
            if value is None:
                continue
            dtype = bool if name in ("success", "in_contact") else np.float64
            array = np.array(value, dtype=dtype, copy=True)
            if name in ("position", "stiffness") and array.ndim == 1:
                array = array[:, None]
            if len(array) != n:
                raise ValueError(f"{name} has {len(array)} rows, rewards has {n}")
            object.__setattr__(self, name, array)

    @property
    def steps(self) -> int:
        return len(self.rewards)


def contact_force(info: Mapping[str, Any]) -> float:
    """Contact force magnitude of one step's info, N (see the module docstring)."""
    if "contact_wrench" in info:
        return float(np.linalg.norm(np.asarray(info["contact_wrench"], dtype=np.float64)[:3]))
    if "contact_force_max" in info:
        return float(info["contact_force_max"])
    if "contact_force" in info:
        return float(np.abs(info["contact_force"]))
    raise KeyError("info has none of contact_wrench, contact_force_max, contact_force")


def record_from_infos(
    infos: Sequence[Mapping[str, Any]],
    rewards: Sequence[float],
    dt: float,
    force_limit: float = np.inf,
    qd: Sequence[np.ndarray] | None = None,
) -> EpisodeRecord:
    """An :class:`EpisodeRecord` from the step infos (not the reset info) and rewards of one episode.

    ``qd`` (one (n_joints,) array per step) supplies joint velocities where the
    info has none (Cartesian arm envs); ``info["qd"]`` wins when present.
    """
    if len(infos) != len(rewards):
        raise ValueError(f"{len(infos)} infos but {len(rewards)} rewards")
    first = infos[0]
    position_key = "ee_pos" if "ee_pos" in first else ("q" if "q" in first else None)
    power = None
    if "tau_cmd" in first and ("qd" in first or qd is not None):
        velocities = [info["qd"] for info in infos] if "qd" in first else list(qd)
        power = [abs(float(np.dot(info["tau_cmd"], v))) for info, v in zip(infos, velocities, strict=True)]
    has_error = "force_error" in first
    return EpisodeRecord(
        dt=dt,
        rewards=np.asarray(rewards, dtype=np.float64),
        force=np.array([contact_force(info) for info in infos]),
        success=np.array([bool(info.get("is_success", False)) for info in infos]),
        force_limit=float(force_limit),
        position=np.array([info[position_key] for info in infos]) if position_key else None,
        stiffness=np.array([info["K"] for info in infos]) if "K" in first else None,
        power=None if power is None else np.array(power),
        force_error=np.array([info["force_error"] for info in infos]) if has_error else None,
        in_contact=np.array([bool(info["in_contact"]) for info in infos]) if "in_contact" in first else None,
        extras={"tank_energy": np.array([info["tank_energy"] for info in infos])} if "tank_energy" in first else {},
    )


def episode_return(record: EpisodeRecord) -> float:
    """Undiscounted sum of the step rewards."""
    return float(record.rewards.sum())


def success(record: EpisodeRecord) -> float:
    """1.0 if ``is_success`` held at any step (the tasks' success latches or ends the episode), else 0.0."""
    return float(record.success.any())


def time_to_success(record: EpisodeRecord) -> float:
    """Time from reset to the end of the first successful step, s (``(t + 1) * dt``); NaN if never."""
    hits = np.flatnonzero(record.success)
    return float((hits[0] + 1) * record.dt) if hits.size else float("nan")


def peak_force(record: EpisodeRecord) -> float:
    """Largest contact force over the episode, N."""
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


def episode_metrics(record: EpisodeRecord) -> dict[str, float]:
    """Every metric of :data:`METRICS` for one episode, as floats (NaN where undefined)."""
    profile = stiffness_profile(record)
    return {
        "success": success(record),
        "return": episode_return(record),
        "time_to_success": time_to_success(record),
        "peak_force": peak_force(record),
        "mean_force": mean_force(record),
        "mean_contact_force": mean_contact_force(record),
        "over_limit_steps": over_limit_steps(record),
        "over_limit_impulse": over_limit_impulse(record),
        "force_rmse": force_rmse(record),
        "energy": energy(record),
        "rms_jerk": rms_jerk(record),
        "mean_stiffness": float(np.mean(profile)),
        "stiffness_std": float(np.std(profile)),
    }
