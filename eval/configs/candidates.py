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
from ...policies.schedules import PhaseSchedule, ScheduledPolicy, ScheduleParams, axis_groups
from ..errors import OracleError


@dataclasses.dataclass(frozen=True)
class Candidate:
    """A way of setting the gains on the scripted trajectory.

    Attributes:
        label: its name in tables.
        kind: ``"fixed"``, ``"hand"`` or ``"optimised"``.
        fixed: per-axis constants ``{"K", "damping_ratio", "M"}`` (lists, physical units) for ``"fixed"``.
        schedule: the schedule otherwise.
    """

    label: str
    kind: str
    fixed: Mapping[str, tuple[float, ...]] | None = None
    schedule: ScheduleParams | None = None

    @classmethod
    def from_description(cls, data: Mapping[str, Any]) -> Candidate:
        """The inverse of :meth:`describe` (an entry of ``results.json["configurations"]``)."""
        if "fixed" in data:
            fixed = {key: tuple(float(v) for v in values) for key, values in data["fixed"].items()}
            return cls(data["label"], data["kind"], fixed=fixed)
        return cls(data["label"], data["kind"], schedule=ScheduleParams.from_dict(data["schedule"]))

    def describe(self) -> dict[str, Any]:
        if self.fixed is not None:
            return {"label": self.label, "kind": self.kind, "fixed": {k: list(v) for k, v in self.fixed.items()}}
        return {"label": self.label, "kind": self.kind, "schedule": self.schedule.as_dict()}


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
    """The policy of a candidate on ``env``: the scripted baseline with constant or scheduled gains."""
    if candidate.kind == "fixed":
        decoded = env.unwrapped.layout.variable_gains
        held = {key: np.array(candidate.fixed[key]) for key in decoded}
        return FixedGainsPolicy(scripted_policy(env), env.unwrapped.layout, **held)
    return ScheduledPolicy(env, PhaseSchedule(env, candidate.schedule))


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
