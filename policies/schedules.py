"""Gain schedules on the scripted baselines: the task's scripted trajectory, with the gains set per step by a rule.

A :class:`ScheduledPolicy` runs a task's scripted baseline
(:func:`~impedance_gym.policies.scripted_policy`) for the trajectory slice of
the action and overwrites the gain slices with what a :class:`PhaseSchedule`
decides from the observation. It has the SB3 ``predict(obs, ...)`` / ``reset()``
interface, so it runs wherever a baseline runs. The env must be in a variable
gains mode (``variable_k``, ``variable_kd`` or ``variable_full``); gains the
mode does not decode stay at the env's fixed gains.

:class:`PhaseSchedule` is the schedule family of the oracle
(:mod:`impedance_gym.eval.oracle`), both for the hand-written schedules
(each task card's ``hand_schedule``) and for the optimised ones (the same
family, its parameters found by CMA-ES). Two phases, read from the observed
contact force alone:

* ``free``: until the observed force first exceeds ``contact_threshold``;
* ``contact``: from then on (latched until :meth:`reset`).

Each phase holds K*, zeta and M* per *axis group* (:func:`axis_groups`:
UnitMass has one axis; Cartesian arms have lateral x-y, vertical z and
rotation). In contact, an optional force loop scales the translational K* (or
one axis group's, ``force_group``) by a factor ``s`` updated each step from the observed force F (N)::

    ln s  <-  ln s + force_gain * (ln force_ref - ln max(F, 0.1 N))     (outside force_deadband)

clipped so K* stays within the gain bounds (no wind-up). ``force_gain = 0`` is a
pure phase schedule; ``force_gain = 1`` sets K* so that the last step's
spring deflection would give ``force_ref``. The rule uses only the
observation (the F/T reading, or UnitMass's force reading), never the true
contact state.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any

import gymnasium as gym
import numpy as np

from ..control.exceptions import ImpedanceGymError
from ..envs.action_space import ActionLayout
from ..envs.robosuite_env import WRENCH_SCALE
from ..envs.task_card import find_card, task_cards
from .scripted import scripted_policy


class ScheduleError(ImpedanceGymError, ValueError):
    """A schedule that cannot run on this env (fixed gains mode, joint space, wrong sizes)."""


def axis_groups(env: gym.Env) -> dict[str, np.ndarray]:
    """Group name -> the gain axes it sets: ``{"axis": [0]}`` (UnitMass, d = 1) or
    ``{"lateral": [0, 1], "vertical": [2], "rotation": [3, 4, 5]}`` (Cartesian arm, d = 6).

    Raises:
        ScheduleError: another gain dimension (joint space).
    """
    d = env.unwrapped.layout.gain_dim
    if d == 1:
        return {"axis": np.array([0])}
    if d == 6 and getattr(env.unwrapped, "space_name", "cartesian") == "cartesian":
        return {"lateral": np.array([0, 1]), "vertical": np.array([2]), "rotation": np.array([3, 4, 5])}
    raise ScheduleError(f"gain schedules need UnitMass (d = 1) or a Cartesian arm (d = 6), got d = {d}")


def force_reader(env: gym.Env) -> Callable[[np.ndarray], float]:
    """The observed contact force magnitude (N) of an observation of ``env``: UnitMass's force reading
    (``observation_layout["force"]``), or the norm of the arm's F/T force (the first 3 entries of
    ``observation_layout["wrench"]``: the sensor's reading, with its noise and delay, as the policy sees it)."""
    layout = env.unwrapped.observation_layout
    if env.unwrapped.layout.gain_dim == 1:
        index = layout["force"].start
        return lambda obs: abs(float(obs[index]))
    wrench = layout["wrench"]
    force = slice(wrench.start, wrench.start + 3)
    scale = float(WRENCH_SCALE[0])  # the obs holds wrench / WRENCH_SCALE; the 3 force entries share one scale

    return lambda obs: scale * float(np.linalg.norm(np.asarray(obs[force], dtype=np.float64)))


@dataclasses.dataclass(frozen=True)
class PhaseGains:
    """Gains of one phase, per axis group (each mapping group name -> value; a missing group keeps the fixed gain).

    Attributes:
        K: stiffness, N/m (N·m/rad for rotation).
        damping_ratio: zeta, dimensionless.
        M: inertia, kg (kg·m² for rotation); used only in ``variable_full``.
    """

    K: Mapping[str, float] = dataclasses.field(default_factory=dict)
    damping_ratio: Mapping[str, float] = dataclasses.field(default_factory=dict)
    M: Mapping[str, float] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        for key in ("K", "damping_ratio", "M"):
            object.__setattr__(self, key, MappingProxyType({k: float(v) for k, v in dict(getattr(self, key)).items()}))


@dataclasses.dataclass(frozen=True)
class ScheduleParams:
    """A two-phase schedule with an optional force loop in contact (see the module docstring).

    Attributes:
        free, contact: gains of each phase.
        contact_threshold: observed force (N) that starts the contact phase.
        force_gain: gain of the contact force loop on ln K* (0: none; 1: one-step correction).
        force_ref: the force the loop aims at, N.
        force_deadband: (low, high) N: no correction while the force is inside (None: always correct).
        force_group: the axis group whose K* the loop scales (None: every translational axis). Wipe-v1 scales
            only ``"vertical"``: a lateral K* that jumps with the normal force throws the tool at its lagging target.
        hold_without_contact: no correction while the observed force is below ``contact_threshold`` after the
            first contact (a lost contact, e.g. an arm joint at its limit, says nothing about the stiffness, and
            winding K* up meanwhile slams the tool down when it returns).
    """

    free: PhaseGains
    contact: PhaseGains
    contact_threshold: float = 1.0
    force_gain: float = 0.0
    force_ref: float = 10.0
    force_deadband: tuple[float, float] | None = None
    force_group: str | None = None
    hold_without_contact: bool = False

    def __post_init__(self) -> None:
        for name in ("contact_threshold", "force_ref"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ScheduleError(f"{name} must be positive and finite, got {value!r}")
        if not (np.isfinite(self.force_gain) and 0.0 <= self.force_gain <= 2.0):
            raise ScheduleError(f"force_gain must be in [0, 2] (the loop diverges above 2), got {self.force_gain!r}")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ScheduleParams:
        """The inverse of :meth:`as_dict` (e.g. a schedule read back from an oracle run's ``results.json``).

        Raises:
            ScheduleError: a bad value (as the constructor); a missing key raises KeyError.
        """
        band = data.get("force_deadband")
        return cls(
            free=PhaseGains(**data["free"]),
            contact=PhaseGains(**data["contact"]),
            contact_threshold=float(data["contact_threshold"]),
            force_gain=float(data["force_gain"]),
            force_ref=float(data["force_ref"]),
            force_deadband=None if band is None else (float(band[0]), float(band[1])),
            force_group=data.get("force_group"),
            hold_without_contact=bool(data.get("hold_without_contact", False)),
        )

    def as_dict(self) -> dict[str, Any]:
        """Plain, JSON-ready form (:meth:`from_dict` reads it back)."""
        out: dict[str, Any] = {
            phase: {key: dict(getattr(getattr(self, phase), key)) for key in ("K", "damping_ratio", "M")}
            for phase in ("free", "contact")
        }
        out.update(
            contact_threshold=self.contact_threshold,
            force_gain=self.force_gain,
            force_ref=self.force_ref,
            force_deadband=None if self.force_deadband is None else list(self.force_deadband),
            force_group=self.force_group,
            hold_without_contact=self.hold_without_contact,
        )
        return out


class PhaseSchedule:
    """The gains of :class:`ScheduleParams` for each observation of one env (stateful: phase latch, force loop).

    Args:
        env: the env (its layout gives the bounds, the fixed gains and the mode).
        params: the schedule.

    Raises:
        ScheduleError: an axis group the env does not have.
    """

    def __init__(self, env: gym.Env, params: ScheduleParams) -> None:
        self.layout: ActionLayout = env.unwrapped.layout
        self.groups = axis_groups(env)
        self.params = params
        self.read_force = force_reader(env)
        d = self.layout.gain_dim
        if params.force_group is None:
            self.translational = np.arange(min(3, d))
        elif params.force_group in self.groups:
            self.translational = self.groups[params.force_group]
        else:
            raise ScheduleError(f"force_group {params.force_group!r} is not one of {list(self.groups)}")
        self._phase_values = {}
        for phase in ("free", "contact"):
            gains: PhaseGains = getattr(params, phase)
            values = {}
            for key in ("K", "damping_ratio", "M"):
                low, high = getattr(self.layout.bounds, key)
                vector = np.array(getattr(self.layout.fixed, key), dtype=np.float64)
                for group, value in getattr(gains, key).items():
                    if group not in self.groups:
                        raise ScheduleError(f"axis group {group!r} is not one of {list(self.groups)}")
                    vector[self.groups[group]] = value
                values[key] = np.clip(vector, low, high)
            self._phase_values[phase] = values
        self.reset()

    def reset(self) -> None:
        """A new episode: the free phase, force-loop factor 1."""
        self.in_contact = False
        self.log_scale = 0.0
        self.phase = "free"

    def __call__(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Gains for this step, ``{"K", "damping_ratio", "M"}`` each (d,), within the bounds."""
        params = self.params
        force = self.read_force(obs)
        if not self.in_contact and force > params.contact_threshold:
            self.in_contact = True
            self.phase = "contact"
        values = {k: v.copy() for k, v in self._phase_values[self.phase].items()}
        if self.in_contact and params.force_gain > 0.0:
            band = params.force_deadband
            held = params.hold_without_contact and force < params.contact_threshold
            if not held and (band is None or not (band[0] <= force <= band[1])):
                self.log_scale += params.force_gain * (math.log(params.force_ref) - math.log(max(force, 0.1)))
            low, high = self.layout.bounds.K
            axes = self.translational
            base = values["K"][axes]
            # Anti-wind-up: the factor stays where every adapted axis is within its bounds.
            lowest = float(np.max(np.log(low[axes] / base)))
            highest = float(np.min(np.log(high[axes] / base)))
            self.log_scale = float(np.clip(self.log_scale, lowest, max(lowest, highest)))
            values["K"][axes] = np.clip(base * math.exp(self.log_scale), low[axes], high[axes])
        return values


class ScheduledPolicy:
    """The task's scripted trajectory with the gains of a schedule: ``predict(obs)`` / ``reset()`` (SB3 style).

    Args:
        env: a single env with a registered scripted baseline, in a variable gains mode.
        schedule: a :class:`PhaseSchedule` (or anything called with the observation that returns per-axis
            ``{"K", "damping_ratio", "M"}``, and has ``reset()``).
        baseline_kwargs: passed to the baseline's class.
        baseline: the trajectory: None (the card's scripted baseline), ``"force_aware"`` (the card's
            force-aware trajectory family, :func:`~.force_aware.force_aware_policy`, ``baseline_kwargs`` its
            params, checked against its ``SEARCH_SPACE``), or a ScriptedPolicy subclass (built as
            ``baseline(env, **baseline_kwargs)``; checked the same way if it has a ``SEARCH_SPACE``).

    Raises:
        ScheduleError: the env is in gains mode ``fixed`` (there is no gain slice to schedule), or ``baseline`` is
            another string.
        NoScriptedPolicyError: no baseline for the env's id.
        ForceAwareError: (``baseline="force_aware"``) no family on the card, no SEARCH_SPACE, a bad param.
    """

    def __init__(
        self,
        env: gym.Env,
        schedule: Any,
        baseline_kwargs: Mapping[str, Any] | None = None,
        baseline: type | str | None = None,
    ) -> None:
        self.layout: ActionLayout = env.unwrapped.layout
        if self.layout.mode == "fixed":
            raise ScheduleError("a gain schedule needs a variable gains mode, got gains='fixed'")
        self.baseline = _baseline(env, baseline, dict(baseline_kwargs or {}))
        self.schedule = schedule
        self._decoded = self.layout.variable_gains

    def reset(self) -> None:
        self.baseline.reset()
        self.schedule.reset()

    def predict(
        self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        action, _ = self.baseline.predict(obs, state, episode_start, deterministic)
        gains = self.schedule(obs)
        encoded = self.layout.encode(**{key: gains[key] for key in self._decoded})
        out = np.array(action, dtype=np.float64, copy=True)
        for name, where in self.layout.slices.items():
            if name != "trajectory":
                out[where] = encoded[where]
        return out.astype(np.float32), None


def _baseline(env: gym.Env, baseline: type | str | None, kwargs: dict[str, Any]) -> Any:
    """The trajectory policy of :class:`ScheduledPolicy` (see its ``baseline`` argument)."""
    if baseline is None:
        return scripted_policy(env, **kwargs)
    from .force_aware import build_trajectory, force_aware_policy

    if isinstance(baseline, str):
        if baseline != "force_aware":
            raise ScheduleError(f"baseline must be None, 'force_aware' or a ScriptedPolicy class, got {baseline!r}")
        return force_aware_policy(env, **kwargs)
    if getattr(baseline, "SEARCH_SPACE", None) is not None:
        return build_trajectory(baseline, env, **kwargs)
    return baseline(env, **kwargs)


def unit_mass_hand(env: gym.Env) -> ScheduleParams:
    """UnitMass-v0: the default gains until contact, then K* corrected onto the band's middle while outside it.

    Free space costs nothing to stiffness (the model is exact), so the free phase keeps the default
    K* = 300 N/m, zeta = 1. At contact the spring's deflection is set by the scripted goal and the
    surface's unknown position; one multiplicative correction per step (force_gain 1) moves K* so that
    deflection gives 10 N, and it stops inside the band, so the hold is not disturbed.
    """
    low, high = env.unwrapped.force_band
    gains = PhaseGains(K={"axis": 300.0}, damping_ratio={"axis": 1.0})
    return ScheduleParams(
        free=gains,
        contact=gains,
        contact_threshold=1.0,
        force_gain=1.0,
        force_ref=0.5 * (low + high),
        force_deadband=(low, high),
    )


def unit_mass_v1_hand(env: gym.Env) -> ScheduleParams:
    """UnitMass-v1: stiff and damped in free motion (K* 3000 N/m, zeta 2: |Z| = 6860 N/m at 15 Hz rejects the
    disturbance), soft and lightly damped in contact (300 N/m, zeta 0.5: |Z| = 783 N/m passes the surface's
    vibration with a small force ripple); no force loop (the guarded press plans the goal from the contact)."""
    return ScheduleParams(
        free=PhaseGains(K={"axis": 3000.0}, damping_ratio={"axis": 2.0}),
        contact=PhaseGains(K={"axis": 300.0}, damping_ratio={"axis": 0.5}),
        contact_threshold=0.5,
    )


def peg_hand(env: gym.Env) -> ScheduleParams:
    """PegInHole-v0: stiff while aligning (the lateral target is reached despite joint friction), then laterally
    and rotationally soft at contact so the chamfer can slide the peg in, vertically moderate to push."""
    return ScheduleParams(
        free=PhaseGains(K={"lateral": 1500.0, "vertical": 1000.0, "rotation": 100.0}, damping_ratio={"lateral": 1.0}),
        contact=PhaseGains(K={"lateral": 150.0, "vertical": 500.0, "rotation": 20.0}, damping_ratio={"lateral": 1.0}),
        contact_threshold=3.0,
    )


def peg_v1_hand(env: gym.Env) -> ScheduleParams:
    """PegInHole-v1: vertically stiff in free motion (the fast approach stops before the uncertain zone), laterally
    soft throughout (the chamfer aligns); at contact a force loop on K* (one correction per step, aiming at the
    middle of the seat-to-break window) holds the press on the floor wherever the hidden floor is."""
    low, high = env.unwrapped.seat_force, env.unwrapped.force_limit
    return ScheduleParams(
        free=PhaseGains(K={"lateral": 150.0, "vertical": 2000.0, "rotation": 50.0}),
        contact=PhaseGains(K={"lateral": 150.0, "vertical": 1000.0, "rotation": 50.0}),
        contact_threshold=3.0,
        force_gain=1.0,
        force_ref=math.sqrt(low * high),
    )


def wipe_hand(env: gym.Env) -> ScheduleParams:
    """Wipe-v0: soft and well damped vertically until contact (the landing impact scales with K*z), then
    stiff laterally to track the markers and moderate vertically (the scripted wiper sets its goal from K*z)."""
    return ScheduleParams(
        free=PhaseGains(K={"lateral": 500.0, "vertical": 150.0, "rotation": 50.0}, damping_ratio={"vertical": 1.5}),
        contact=PhaseGains(
            K={"lateral": 1500.0, "vertical": 300.0, "rotation": 100.0}, damping_ratio={"vertical": 1.0}
        ),
        contact_threshold=3.0,
    )


def wipe_v1_hand(env: gym.Env) -> ScheduleParams:
    """Wipe-v1: land at a moderate K*z (400 N/m: the landing impact is the arm's momentum, about the same at any
    K*z), then, from the first observed contact (1 N), a slow force loop on the vertical K* alone (gain 0.2 per
    step, outside 7-13 N, held while contact is lost) that finds the K*z whose spring, pressed to the unknown
    penetration, gives the band's middle. Laterally stiff throughout (1500 N/m) to follow the markers."""
    low, high = env.unwrapped.force_band
    gains = PhaseGains(K={"lateral": 1500.0, "vertical": 400.0, "rotation": 50.0}, damping_ratio={"vertical": 1.0})
    middle, half = 0.5 * (low + high), 0.3 * (high - low)
    return ScheduleParams(
        free=gains,
        contact=gains,
        contact_threshold=1.0,
        force_gain=0.2,
        force_ref=middle,
        force_deadband=(middle - half, middle + half),
        force_group="vertical",
        hold_without_contact=True,
    )


def door_hand(env: gym.Env) -> ScheduleParams:
    """Door-v0: the default gains while reaching and hooking, then soft translation and rotation once the hand
    pulls on the handle, so arc errors of the virtual trajectory cost little force."""
    return ScheduleParams(
        free=PhaseGains(K={"lateral": 500.0, "vertical": 500.0, "rotation": 50.0}),
        contact=PhaseGains(K={"lateral": 200.0, "vertical": 300.0, "rotation": 20.0}),
        contact_threshold=5.0,
    )


def feeder_insert_hand(env: gym.Env) -> ScheduleParams:
    """FeederInsert-v0: heavy, stiff and damped laterally until contact (M* 4 x Lambda, K* 5000 N/m, zeta 2:
    |Z(15 Hz)| = 3.3e5 N/m holds the tool vibration's error circle to 24 µm at 8 N), then light (M* 0.75 x Lambda,
    floored to about 7 kg), zeta 1 laterally (|Z| = 6.7e4 N/m: the vibrating hole's step-mean lateral force is 30 N
    at 0.7 mm, below the 40 N jam limit). Vertically stiff (5000 N/m) throughout to push; the contact threshold
    (12 N) lies above the tool vibration's F/T reading (at most 8 N). M* is a multiple of diag Lambda here
    (relative bounds); no force loop (the force-aware trajectory regulates the press)."""
    return ScheduleParams(
        free=PhaseGains(
            K={"lateral": 5000.0, "vertical": 5000.0, "rotation": 50.0},
            damping_ratio={"lateral": 2.0, "vertical": 1.0, "rotation": 1.0},
            M={"lateral": 4.0, "vertical": 1.0, "rotation": 1.0},
        ),
        contact=PhaseGains(
            K={"lateral": 500.0, "vertical": 5000.0, "rotation": 50.0},
            damping_ratio={"lateral": 1.0, "vertical": 1.0, "rotation": 1.0},
            M={"lateral": 0.75, "vertical": 1.0, "rotation": 1.0},
        ),
        contact_threshold=14.0,
    )


def hand_schedule(env: gym.Env) -> ScheduleParams:
    """The hand-written schedule that ``env``'s task card names (its ``hand_schedule``), for ``env``.

    Raises:
        ScheduleError: ``"no hand-written schedule for 'x'; registered: [...]"``.
    """
    env_id = env.spec.id if env.spec is not None else None
    card = find_card(env_id)
    if card is None or card.hand_schedule is None:
        registered = sorted(card.id for card in task_cards() if card.hand_schedule is not None)
        raise ScheduleError(f"no hand-written schedule for {env_id!r}; registered: {registered}")
    module, _, name = card.hand_schedule.partition(":")
    return getattr(importlib.import_module(module), name)(env)
