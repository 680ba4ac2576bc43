"""Force-aware trajectory families (issue 27): a guarded approach, then force regulation through the virtual target.

The oracle's scripted trajectories (:mod:`.scripted`) do not know the hidden contact height, so a gap found on them
may be the trajectory's, not the gains'. A **force-aware trajectory** reads the F/T (or force) reading in the
observation and moves the virtual target on it, at fixed gains:

1. a **guarded approach** along an axis: move at ``approach_speed`` (m/s) until the measured force along the
   contact axis exceeds ``contact_threshold`` (N);
2. **admittance** from then on: the target moves along the axis by ``admittance_gain * (force_ref - F)`` per
   policy step (m; ``admittance_gain`` in m/N per step), clipped to ``max_speed`` (m/s); while the force is
   below ``contact_threshold`` again (contact lost) it moves no faster than ``approach_speed`` towards contact.

Against a rigid surface at stiffness K* in force the force then follows ``F <- F + K* g (F_ref - F)`` per step,
stable for ``K* g < 2``; ``g`` is searched on a log scale.

**The interface** (what the oracle and a task's card rely on; a new task implements it):

* the task card's ``force_aware_trajectory`` names the class, ``"module:Class"``
  (:class:`~impedance_gym.envs.task_card.TaskCard`);
* the class is a :class:`~.scripted.ScriptedPolicy` subclass built as ``Class(env, **params)``, every param a
  keyword argument with a default (the defaults are CMA-ES's start, :func:`trajectory_defaults`);
* it has a class attribute ``SEARCH_SPACE: ClassVar[Mapping[str, tuple]]``: param name -> ``(low, high)``
  (searched linearly) or ``(low, high, "log")`` (log-uniformly, ``0 < low``), each a constructor param whose
  default lies in the range; params it leaves out are not searched;
* it reads only the observation (the F/T reading through ``env.unwrapped.observation_layout``) and what a policy
  could know, and leaves the gain slices at the env's fixed gains (``layout.encode`` with no gain given), so
  :class:`~impedance_gym.policies.FixedGainsPolicy` and :class:`~.schedules.ScheduledPolicy`
  (``baseline="force_aware"``) can overwrite them.

:func:`force_aware_policy` builds the card's class on an env, checking the params (:func:`check_trajectory_params`).

The families here: :class:`GuardedAdmittanceArm` (a Cartesian arm, generic), :class:`PegGuardedInsert`
(PegInHole-v0/v1), :class:`WipeGuardedAdmittance` (Wipe-v0/v1), :class:`UnitMassGuardedAdmittance` (UnitMass-v0/v1).
"""

from __future__ import annotations

import importlib
import inspect
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from ..control.exceptions import ImpedanceGymError
from ..envs.peg_in_hole_v0 import POSITION_SCALE
from ..envs.robosuite_env import WRENCH_SCALE
from ..envs.task_card import find_card, task_cards
from .scripted import ScriptedPolicy, WipeNominalSweep


class ForceAwareError(ImpedanceGymError, ValueError):
    """Base of the force-aware trajectory interface's errors."""


class NoForceAwareTrajectoryError(ForceAwareError):
    """The env's task card names no force-aware trajectory family."""


class NoSearchSpaceError(ForceAwareError):
    """A force-aware class without a usable ``SEARCH_SPACE`` (missing, malformed, a param without a default, a
    default outside its range), or not a ScriptedPolicy subclass."""


class UnknownTrajectoryParamError(ForceAwareError):
    """A param the force-aware class's constructor does not take."""


class TrajectoryParamRangeError(ForceAwareError):
    """A searched param outside its ``SEARCH_SPACE`` range (or not a finite number)."""


def trajectory_defaults(cls: type) -> dict[str, Any]:
    """The constructor's keyword params and their defaults (``env`` excluded): CMA-ES's start.

    Raises:
        NoSearchSpaceError: a param without a default.
    """
    out = {}
    for name, param in inspect.signature(cls.__init__).parameters.items():
        if name in ("self", "env") or param.kind in (param.VAR_KEYWORD, param.VAR_POSITIONAL):
            continue
        if param.default is param.empty:
            raise NoSearchSpaceError(f"{cls.__name__}: param {name!r} has no default (every param needs one)")
        out[name] = param.default
    return out


def search_space(cls: type) -> dict[str, tuple[float, float, str]]:
    """``cls.SEARCH_SPACE`` checked and normalised: name -> ``(low, high, "linear" | "log")``.

    Raises:
        NoSearchSpaceError: ``cls`` is no ScriptedPolicy subclass, has no (or an empty or malformed)
            ``SEARCH_SPACE``, or a searched name is no constructor param with a default inside its range.
    """
    if not (isinstance(cls, type) and issubclass(cls, ScriptedPolicy)):
        raise NoSearchSpaceError(f"a force-aware trajectory must be a ScriptedPolicy subclass, got {cls!r}")
    space = getattr(cls, "SEARCH_SPACE", None)
    if not isinstance(space, Mapping) or not space:
        raise NoSearchSpaceError(f"{cls.__name__} has no SEARCH_SPACE (param -> (low, high) or (low, high, 'log'))")
    defaults = trajectory_defaults(cls)
    out = {}
    for name, entry in space.items():
        entry = tuple(entry)
        scale = entry[2] if len(entry) == 3 else "linear"
        try:
            low, high = float(entry[0]), float(entry[1])
        except (TypeError, ValueError, IndexError):
            low = high = math.nan
        if len(entry) not in (2, 3) or scale not in ("linear", "log") or not (np.isfinite([low, high]).all()
                                                                               and low < high):  # fmt: skip
            raise NoSearchSpaceError(f"{cls.__name__}.SEARCH_SPACE[{name!r}] must be (low, high) or (low, high, "
                                     f"'log') with low < high, got {entry!r}")  # fmt: skip
        if scale == "log" and low <= 0:
            raise NoSearchSpaceError(f"{cls.__name__}.SEARCH_SPACE[{name!r}] is log-scaled and needs low > 0")
        if name not in defaults:
            raise NoSearchSpaceError(f"{cls.__name__}.SEARCH_SPACE names {name!r}, not a param of its constructor")
        if not low <= float(defaults[name]) <= high:
            raise NoSearchSpaceError(f"{cls.__name__}: the default {name} = {defaults[name]!r} is outside "
                                     f"SEARCH_SPACE [{low:g}, {high:g}]")  # fmt: skip
        out[name] = (low, high, scale)
    return out


def check_trajectory_params(cls: type, params: Mapping[str, Any]) -> dict[str, Any]:
    """``params`` over ``cls``'s defaults, checked: every name a constructor param, every searched one a finite
    number in its range. Returns the full param dict.

    Raises:
        NoSearchSpaceError: as :func:`search_space`.
        UnknownTrajectoryParamError: ``"PegGuardedInsert has no param 'x'; its params: [...]"``.
        TrajectoryParamRangeError: ``"PegGuardedInsert: force_ref = 500 is outside SEARCH_SPACE [10, 60]"``.
    """
    space = search_space(cls)
    defaults = trajectory_defaults(cls)
    unknown = sorted(set(params) - set(defaults))
    if unknown:
        raise UnknownTrajectoryParamError(f"{cls.__name__} has no param {unknown[0]!r}; its params: {sorted(defaults)}")
    for name, value in params.items():
        if name not in space:
            continue
        low, high, _ = space[name]
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = math.nan
        # 1e-9 relative: a value decoded from the search's unit cube may land a rounding error past an end
        if not (np.isfinite(number) and low - 1e-9 * abs(low) <= number <= high + 1e-9 * abs(high)):
            raise TrajectoryParamRangeError(f"{cls.__name__}: {name} = {value!r} is outside SEARCH_SPACE "
                                            f"[{low:g}, {high:g}]")  # fmt: skip
    return {**defaults, **params}


def force_aware_class(env: gym.Env | str) -> type:
    """The force-aware class that ``env``'s (or the id's) task card names, checked (:func:`search_space`).

    Raises:
        NoForceAwareTrajectoryError: ``"no force-aware trajectory for 'x'; registered: [...]"``.
        NoSearchSpaceError: the class has no usable SEARCH_SPACE.
    """
    env_id = env if isinstance(env, str) else (env.spec.id if env.spec is not None else None)
    card = find_card(env_id)
    if card is None or card.force_aware_trajectory is None:
        registered = sorted(c.id for c in task_cards() if c.force_aware_trajectory is not None)
        raise NoForceAwareTrajectoryError(f"no force-aware trajectory for {env_id!r}; registered: {registered}")
    module, _, name = card.force_aware_trajectory.partition(":")
    cls = getattr(importlib.import_module(module), name)
    search_space(cls)
    return cls


def has_force_aware_trajectory(env: gym.Env | str) -> bool:
    """Whether ``env``'s task card names a force-aware family."""
    env_id = env if isinstance(env, str) else (env.spec.id if env.spec is not None else None)
    card = find_card(env_id)
    return card is not None and card.force_aware_trajectory is not None


def build_trajectory(cls: type, env: gym.Env, **params: Any) -> ScriptedPolicy:
    """``cls(env, **params)`` after :func:`check_trajectory_params`."""
    check_trajectory_params(cls, params)
    return cls(env, **params)


def force_aware_policy(env: gym.Env, **params: Any) -> ScriptedPolicy:
    """The card's force-aware trajectory on ``env`` with ``params`` (the rest at their defaults).

    Raises:
        NoForceAwareTrajectoryError, NoSearchSpaceError, UnknownTrajectoryParamError, TrajectoryParamRangeError.
    """
    return build_trajectory(force_aware_class(env), env, **params)


def admittance_step(force: float, approach: float, threshold: float, gain: float, force_ref: float, limit: float):
    """The target's move along the contact axis this step (m, towards contact positive) once in contact:
    ``gain (force_ref - force)`` clipped to ``[-limit, limit]``, and at most ``approach`` while ``force`` is
    below ``threshold`` (contact lost: approach again at the guarded speed)."""
    step = float(np.clip(gain * (force_ref - force), -limit, limit))
    return min(step, approach) if force < threshold else step


class ForceFilter:
    """A first-order low-pass of the force the admittance acts on: ``F_f <- a F_f + (1 - a) F`` per policy step
    (``a = 0``: the raw reading). A contact that rings faster than the policy (a heavy tool bouncing on a stiff
    table) otherwise drives the admittance into a limit cycle; the latch on first contact reads the raw force."""

    def __init__(self, weight: float) -> None:
        self.weight = float(weight)
        self.value: float | None = None

    def reset(self) -> None:
        self.value = None

    def __call__(self, force: float) -> float:
        self.value = force if self.value is None else self.weight * self.value + (1.0 - self.weight) * force
        return self.value


# -- a generic Cartesian arm family ---------------------------------------------------------------------------------
class GuardedAdmittanceArm(ScriptedPolicy):
    """A Cartesian arm: a guarded approach along ``APPROACH_AXIS`` (world frame, default down), then admittance on
    the F/T force along it. Subclasses add the motion across the axis and the orientation (:meth:`free_move`,
    :meth:`turn`) and when the guarded approach starts (:meth:`ready`); this class moves only along the axis.

    The measured force along the axis is ``F . axis`` with F the F/T reading's force (the wrench the robot exerts
    on the environment, so pressing along the axis reads positive).

    Args:
        env: a Cartesian arm env.
        approach_speed: guarded approach speed, m/s.
        contact_threshold: force along the axis that ends the approach, N.
        admittance_gain: target move per N of force error per step, m/N.
        force_ref: the force regulated in contact, N.
        max_speed: the largest target speed in contact, m/s.
        force_filter: weight ``a`` of :class:`ForceFilter` on the force the admittance reads, in [0, 1).
    """

    APPROACH_AXIS: ClassVar[tuple[float, float, float]] = (0.0, 0.0, -1.0)
    SEARCH_SPACE: ClassVar[Mapping[str, tuple]] = {
        "approach_speed": (0.005, 0.1, "log"),
        "contact_threshold": (0.5, 10.0, "log"),
        "admittance_gain": (1e-6, 1e-3, "log"),
        "force_ref": (1.0, 60.0, "log"),
        "max_speed": (0.005, 0.2, "log"),
        "force_filter": (0.0, 0.9),
    }

    def __init__(self, env: gym.Env, approach_speed: float = 0.02, contact_threshold: float = 3.0,
                 admittance_gain: float = 3e-5, force_ref: float = 10.0, max_speed: float = 0.04,
                 force_filter: float = 0.0) -> None:  # fmt: skip
        super().__init__(env)
        self.filter = ForceFilter(force_filter)
        if getattr(self.unwrapped, "space_name", None) != "cartesian":
            raise ValueError(f"{type(self).__name__} needs space='cartesian'")
        self.approach_speed, self.contact_threshold = float(approach_speed), float(contact_threshold)
        self.admittance_gain, self.force_ref = float(admittance_gain), float(force_ref)
        self.max_speed = float(max_speed)
        self.axis = np.asarray(self.APPROACH_AXIS, dtype=float) / np.linalg.norm(self.APPROACH_AXIS)
        wrench = self.unwrapped.observation_layout["wrench"]
        self._force = slice(wrench.start, wrench.start + 3)
        self.offset_slice = self.unwrapped.observation_layout["target_offset"]
        self.scale_p, self.scale_r = self.unwrapped.trajectory_scale
        self.dt = 1.0 / float(self.unwrapped.control_freq)
        self.reset()

    def reset(self) -> None:
        self.approaching = False
        self.in_contact = False
        self.filter.reset()

    def axis_force(self, obs: np.ndarray) -> float:
        """The F/T force along the approach axis, N."""
        return float(np.asarray(obs[self._force], dtype=float) @ (WRENCH_SCALE[:3] * self.axis))

    def ready(self, obs: np.ndarray) -> bool:
        """Whether the guarded approach starts at this step (latched)."""
        return True

    def free_move(self, obs: np.ndarray) -> np.ndarray:
        """The target's translation this step (m, (3,)) before and across the approach; its component along the
        axis is replaced once the approach has started."""
        return np.zeros(3)

    def turn(self, obs: np.ndarray) -> np.ndarray:
        """The target's rotation this step (rad, world-frame rotation vector (3,))."""
        return np.zeros(3)

    def axis_step(self, force: float) -> float:
        """The move along the axis this step, m (towards contact positive)."""
        approach = self.approach_speed * self.dt
        if not self.in_contact:
            return approach
        return admittance_step(self.filter(force), approach, self.contact_threshold, self.admittance_gain,
                               self.force_ref, self.max_speed * self.dt)  # fmt: skip

    def action(self, obs: np.ndarray) -> np.ndarray:
        force = self.axis_force(obs)
        if self.approaching and not self.in_contact and force > self.contact_threshold:
            self.in_contact = True
        move = np.asarray(self.free_move(obs), dtype=float)
        self.approaching = self.approaching or self.ready(obs)
        if self.approaching:
            move = move - self.axis * float(move @ self.axis) + self.axis * self.axis_step(force)
        rotation = np.clip(self.turn(obs) / self.scale_r, -1, 1)
        trajectory = np.concatenate((np.clip(move / self.scale_p, -1, 1), rotation))
        return self.layout.encode(trajectory=trajectory)


class PegGuardedInsert(GuardedAdmittanceArm):
    """PegInHole-v0/v1: align over the observed hole (as :class:`~.scripted.PegAlignAndDescend`), descend fast to
    ``slow_zone`` above the observed (v1: nominal) top, then a guarded descent and admittance on the insertion force
    (the F/T force along -z), the lateral target frozen so the chamfer and the lateral compliance centre the peg.

    Reads only the observation (hole offset, tilt and yaw, the target offset, the F/T reading).

    Args:
        env: a PegInHole env, Cartesian space.
        approach_speed, contact_threshold, admittance_gain, force_ref, max_speed, force_filter: as
            :class:`GuardedAdmittanceArm`
            (searched; defaults: 1 cm/s, 3 N, 1e-4 m/N, 42 N (v1's seat-to-break window's middle), 2 cm/s).
        descent_rate: the fast descent above ``slow_zone``, m per step.
        slow_zone: where the guarded descent starts, m above the observed top (v1: 3 mm above the highest top).
        align_tolerance: m; align_steps: the most steps spent aligning.
    """

    SEARCH_SPACE: ClassVar[Mapping[str, tuple]] = {
        "approach_speed": (0.002, 0.05, "log"),
        "contact_threshold": (1.0, 20.0, "log"),
        "admittance_gain": (1e-6, 2e-4, "log"),
        "force_ref": (10.0, 58.0),
        "max_speed": (0.002, 0.1, "log"),
        "force_filter": (0.0, 0.9),
    }

    def __init__(self, env: gym.Env, approach_speed: float = 0.01, contact_threshold: float = 3.0,
                 admittance_gain: float = 1e-4, force_ref: float = 42.0, max_speed: float = 0.02,
                 force_filter: float = 0.0, descent_rate: float = 0.0075, slow_zone: float = 0.013,
                 align_tolerance: float = 0.001, align_steps: int = 30) -> None:  # fmt: skip
        super().__init__(env, approach_speed, contact_threshold, admittance_gain, force_ref, max_speed, force_filter)
        base = self.unwrapped
        self.task_slice = base.observation_layout["task"]
        self.task_entries = base.task_observation_layout.slices()
        self.descent_rate, self.slow_zone = float(descent_rate), float(slow_zone)
        self.align_tolerance, self.align_steps = float(align_tolerance), int(align_steps)

    def reset(self) -> None:
        super().reset()
        self.descending = False
        self.steps = 0
        self.bias = np.zeros(2)

    def _task(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        task, entries = np.asarray(obs[self.task_slice], dtype=float), self.task_entries
        return task[entries["hole_offset"]] * POSITION_SCALE, task[entries["tilt"]], float(task[entries["yaw"]][0])

    def ready(self, obs: np.ndarray) -> bool:
        to_hole, _, _ = self._task(obs)
        return self.descending and -to_hole[2] < self.slow_zone

    def free_move(self, obs: np.ndarray) -> np.ndarray:
        to_hole, _, _ = self._task(obs)  # observed hole top minus tip, m
        offset = np.asarray(obs[self.offset_slice], dtype=float)
        self.steps += 1
        if not self.descending:
            if np.hypot(*to_hole[:2]) < self.align_tolerance or self.steps > self.align_steps:
                self.descending = True
            else:
                self.bias += 0.3 * to_hole[:2]  # integral term: low stiffness leaves the arm short (joint friction)
        move = np.zeros(3)
        if self.descending:
            move[2] = -self.descent_rate
            if self.in_contact:  # the chamfer and the lateral compliance centre the peg from here
                return move
            self.bias += 0.3 * to_hole[:2]  # keep aligning on the way down: a frozen target drifts (joint friction)
        else:
            move[2] = -offset[2]
        move[:2] = to_hole[:2] + self.bias - offset[:2]
        return move

    def turn(self, obs: np.ndarray) -> np.ndarray:
        _, (axis_x, axis_y), yaw_error = self._task(obs)
        offset = np.asarray(obs[self.offset_slice], dtype=float)
        return np.array([-axis_y, axis_x, -yaw_error]) - offset[3:]


class WipeGuardedAdmittance(WipeNominalSweep):
    """Wipe-v0/v1: :class:`~.scripted.WipeNominalSweep`'s hover, landing and sweep, with a guarded landing (at
    ``approach_speed`` below ``slow_height``, until the F/T normal force exceeds ``contact_threshold``) and, from
    then on, admittance on the normal force instead of a goal at a fixed depth. The lateral sweep is the baseline's
    (``mode``: greedy over the unwiped markers, or a raster of the dirt area).

    Args:
        env: a Wipe env.
        approach_speed: landing speed below ``slow_height``, m/s.
        contact_threshold: normal force that counts as landed, N.
        admittance_gain: m/N per step; force_ref: N (Wipe's band middle 10 N); max_speed: m/s, in contact.
        force_filter: as :class:`GuardedAdmittanceArm`.
        mode, speed, slow_height: as :class:`~.scripted.WipeNominalSweep`.
    """

    SEARCH_SPACE: ClassVar[Mapping[str, tuple]] = {
        "approach_speed": (0.005, 0.08, "log"),
        "contact_threshold": (0.5, 5.0, "log"),
        "admittance_gain": (1e-6, 2e-3, "log"),
        "force_ref": (6.0, 14.0),
        "max_speed": (0.005, 0.1, "log"),
        "force_filter": (0.0, 0.9),
    }

    def __init__(self, env: gym.Env, approach_speed: float = 0.04, contact_threshold: float = 2.0,
                 admittance_gain: float = 1e-4, force_ref: float = 10.0, max_speed: float = 0.02,
                 force_filter: float = 0.8, mode: str = "greedy", speed: float = 0.012,
                 slow_height: float = 0.06) -> None:  # fmt: skip
        control_freq = float(env.unwrapped.control_freq)
        # The goal before landing lies 5 cm below the observed top: past any table (v1: ±2 cm), so the landing
        # ends on the force, not on the goal.
        super().__init__(env, mode=mode, speed=speed, depth=0.05, slow_height=slow_height,
                         landing_speed=float(approach_speed) / control_freq, approach_speed=0.006)  # fmt: skip
        self.contact_force = float(contact_threshold)
        self.approach_speed_mps, self.contact_threshold = float(approach_speed), float(contact_threshold)
        self.admittance_gain, self.force_ref = float(admittance_gain), float(force_ref)
        self.max_speed = float(max_speed)
        self.dt = 1.0 / control_freq
        self.filter = ForceFilter(force_filter)

    def reset(self) -> None:
        super().reset()
        if hasattr(self, "filter"):  # the base constructor resets before the filter exists
            self.filter.reset()

    def action(self, obs: np.ndarray) -> np.ndarray:
        action = super().action(obs)  # plans, updates the landing latch, sweeps and turns
        if self._landed:
            normal = -float(obs[self._normal_index]) * WRENCH_SCALE[2]
            down = admittance_step(self.filter(normal), self.approach_speed_mps * self.dt, self.contact_threshold,
                                   self.admittance_gain, self.force_ref, self.max_speed * self.dt)  # fmt: skip
            action[2] = np.clip(-down / self.unwrapped.trajectory_scale[0], -1.0, 1.0)
        return self.layout.encode(trajectory=action[: self.layout.trajectory_dim])


class UnitMassGuardedAdmittance(ScriptedPolicy):
    """UnitMass-v0/v1: full speed to ``margin_sigmas`` standard deviations of the estimate's error before the
    observed surface estimate, then ``approach_speed`` until the force reading (or the step's peak) exceeds
    ``contact_threshold``, then admittance on the force reading: the goal moves by
    ``admittance_gain * (force_ref - F)`` per step, at most ``max_speed``.

    Reads the observation (position, force, peak force, goal, surface estimate) and the env's constants a policy
    knows (``max_increment``, ``control_freq``, the estimate's standard deviation ``surface_noise``).

    Args:
        env: a UnitMass env.
        approach_speed: m/s; margin_sigmas: -; contact_threshold: N; admittance_gain: m/N per step;
        force_ref: N (the band's middle, 10 N); max_speed: m/s; force_filter: as :class:`GuardedAdmittanceArm`.
    """

    SEARCH_SPACE: ClassVar[Mapping[str, tuple]] = {
        "approach_speed": (0.01, 0.4, "log"),
        "margin_sigmas": (0.0, 4.0),
        "contact_threshold": (0.2, 5.0, "log"),
        "admittance_gain": (1e-5, 1e-2, "log"),
        "force_ref": (6.0, 14.0),
        "max_speed": (0.01, 0.4, "log"),
        "force_filter": (0.0, 0.9),
    }

    def __init__(self, env: gym.Env, approach_speed: float = 0.05, margin_sigmas: float = 2.5,
                 contact_threshold: float = 0.5, admittance_gain: float = 5e-4, force_ref: float = 10.0,
                 max_speed: float = 0.1, force_filter: float = 0.0) -> None:  # fmt: skip
        super().__init__(env)
        self.filter = ForceFilter(force_filter)
        self.approach_speed, self.margin_sigmas = float(approach_speed), float(margin_sigmas)
        self.contact_threshold, self.admittance_gain = float(contact_threshold), float(admittance_gain)
        self.force_ref, self.max_speed = float(force_ref), float(max_speed)
        layout = self.unwrapped.observation_layout
        self._force, self._peak, self._goal, self._estimate = (
            layout[k].start for k in ("force", "peak_force", "goal", "surface_estimate")
        )
        self.in_contact = False

    def reset(self) -> None:
        self.in_contact = False
        self.filter.reset()

    def action(self, obs: np.ndarray) -> np.ndarray:
        env = self.unwrapped
        dt, top = 1.0 / env.control_freq, env.max_increment
        force = float(obs[self._force])
        if not self.in_contact and max(force, float(obs[self._peak])) > self.contact_threshold:
            self.in_contact = True
        goal = float(obs[self._goal])
        if not self.in_contact:
            slow_from = float(obs[self._estimate]) - self.margin_sigmas * env.surface_noise
            increment = min(top, slow_from - goal) if goal < slow_from else self.approach_speed * dt
            increment = max(increment, self.approach_speed * dt)
        else:
            increment = admittance_step(self.filter(force), self.approach_speed * dt, self.contact_threshold,
                                        self.admittance_gain, self.force_ref, self.max_speed * dt)  # fmt: skip
        return self.layout.encode(trajectory=np.array([increment / top]))


__all__ = [
    "ForceAwareError",
    "GuardedAdmittanceArm",
    "NoForceAwareTrajectoryError",
    "NoSearchSpaceError",
    "PegGuardedInsert",
    "TrajectoryParamRangeError",
    "UnitMassGuardedAdmittance",
    "UnknownTrajectoryParamError",
    "WipeGuardedAdmittance",
    "admittance_step",
    "build_trajectory",
    "check_trajectory_params",
    "force_aware_class",
    "force_aware_policy",
    "has_force_aware_trajectory",
    "search_space",
    "trajectory_defaults",
]
