"""The oracle's candidates: ways of setting the gains on a task's scripted trajectory, and an oracle run's choice.

A :class:`Candidate` is constant gains (a grid point, :func:`fixed_candidate`) or a gain schedule
(:class:`~impedance_gym.policies.schedules.ScheduleParams`); :func:`make_policy` turns it into a policy on an env.
:func:`oracle_run` reads the two configurations an ``impedance-gym oracle`` run judged (its best fixed gains and
its best schedule) back from its ``results.json``, for the eval (:class:`~.configuration.OracleConfiguration`)
and the campaign figures. The oracle itself (:mod:`impedance_gym.eval.oracle`) searches and chooses them.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ...policies import FixedGainsPolicy, scripted_policy
from ...policies.force_aware import force_aware_policy
from ...policies.schedules import PhaseSchedule, ScheduledPolicy, ScheduleParams, axis_groups
from ..errors import OracleError


@dataclasses.dataclass(frozen=True)
class Candidate:
    """A way of setting the gains on the scripted trajectory.

    Attributes:
        label: its name in tables.
        kind: ``"fixed"``, ``"hand"`` or ``"optimised"`` on the scripted trajectory; ``"fixed_traj"`` or
            ``"optimised_traj"`` on the task's force-aware trajectory (issue 27).
        fixed: per-axis constants ``{"K", "damping_ratio", "M"}`` (lists, physical units) for the fixed kinds.
        schedule: the schedule otherwise.
        trajectory: None (the task's scripted trajectory) or the params of its card's force-aware trajectory
            family (:func:`~impedance_gym.policies.force_aware.force_aware_policy`).
    """

    label: str
    kind: str
    fixed: Mapping[str, tuple[float, ...]] | None = None
    schedule: ScheduleParams | None = None
    trajectory: Mapping[str, Any] | None = None

    @classmethod
    def from_description(cls, data: Mapping[str, Any]) -> Candidate:
        """The inverse of :meth:`describe` (an entry of ``results.json["configurations"]``)."""
        trajectory = data.get("trajectory")
        trajectory = None if trajectory is None else dict(trajectory)
        if "fixed" in data:
            fixed = {key: tuple(float(v) for v in values) for key, values in data["fixed"].items()}
            return cls(data["label"], data["kind"], fixed=fixed, trajectory=trajectory)
        schedule = ScheduleParams.from_dict(data["schedule"])
        return cls(data["label"], data["kind"], schedule=schedule, trajectory=trajectory)

    def describe(self) -> dict[str, Any]:
        extra = {} if self.trajectory is None else {"trajectory": dict(self.trajectory)}
        if self.fixed is not None:
            fixed = {k: list(v) for k, v in self.fixed.items()}
            return {"label": self.label, "kind": self.kind, "fixed": fixed, **extra}
        return {"label": self.label, "kind": self.kind, "schedule": self.schedule.as_dict(), **extra}


def fixed_candidate(env: gym.Env, point: Mapping[str, Mapping[str, float]], label: str | None = None) -> Candidate:
    """A fixed-gains candidate from a grid point (group -> value; ``"all"`` for every axis); the other axes keep
    the env's fixed gains, and every value is clipped to the env's gain bounds (the action can only hold those)."""
    layout = env.unwrapped.layout
    groups = axis_groups(env)
    values = {}
    for key in ("K", "damping_ratio", "M"):
        vector = np.array(getattr(layout.fixed, key), dtype=np.float64)
        for group, value in point.get(key, {}).items():
            vector[groups[group] if group != "all" else slice(None)] = value
        low, high = getattr(layout.bounds, key)
        values[key] = tuple(np.clip(vector, low, high).tolist())
    if label is None:
        shown = [
            f"{key}_{group}={value:g}"
            for key in ("K", "damping_ratio", "M")
            for group, value in point.get(key, {}).items()
        ]
        label = "fixed " + " ".join(shown)
    return Candidate(label, "fixed", fixed=values)


def make_policy(candidate: Candidate, env: gym.Env) -> Any:
    """The policy of a candidate on ``env``: the scripted baseline (or, with ``trajectory``, the card's force-aware
    trajectory with those params) with constant or scheduled gains."""
    trajectory = candidate.trajectory
    if candidate.fixed is not None:
        decoded = env.unwrapped.layout.variable_gains
        held = {key: np.array(candidate.fixed[key]) for key in decoded}
        base = scripted_policy(env) if trajectory is None else force_aware_policy(env, **trajectory)
        return FixedGainsPolicy(base, env.unwrapped.layout, **held)
    if trajectory is None:
        return ScheduledPolicy(env, PhaseSchedule(env, candidate.schedule))
    return ScheduledPolicy(env, PhaseSchedule(env, candidate.schedule), trajectory, baseline="force_aware")


def oracle_run(run_dir: Path | str) -> tuple[dict[str, Any], Candidate, Candidate]:
    """An oracle run's ``results.json`` and its two judged configurations: (results, best fixed, best schedule).

    Raises:
        OracleError: ``"no oracle run in 'x' (results.json missing or unreadable)"``.
    """
    path = Path(run_dir) / "results.json"
    try:
        results = json.loads(path.read_text())
        configurations = {c["label"]: Candidate.from_description(c) for c in results["configurations"]}
        best_fixed = next(c for c in configurations.values() if c.kind == "fixed")
        if "settings" not in results:  # a run without its settings is no run: raise here, not in a caller
            raise KeyError("settings")
        return results, best_fixed, configurations[results["best_schedule"]]
    except (OSError, ValueError, KeyError, StopIteration):
        raise OracleError(f"no oracle run in {str(run_dir)!r} (results.json missing or unreadable)") from None
