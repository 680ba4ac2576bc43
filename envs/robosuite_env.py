"""Base class of the robosuite-backed tasks: the Gymnasium side of the impedance law.

Each task file subclasses :class:`RobosuiteImpedanceEnv` and says which
robosuite task to build, what it observes and how it is rewarded. This class
owns what every task shares:

* the action (:mod:`impedance_gym.envs.action_space`): a virtual-trajectory
  increment plus, by gains mode, stiffness, damping ratio and inertia;
* the virtual trajectory: each action moves the virtual target by at most
  ``trajectory_scale`` per policy step, and the target is kept, per axis, within
  ``max_spring_wrench / K*`` of the measured pose (K* in force), so the spring's
  wrench at the target stays within ``max_spring_wrench`` whatever the gains, and
  the spring keeps its meaning across steps (``docs/physics.md``);
* the inertia action: M* is decoded relative to the arm's own inertia (``gain_bounds["M"]``
  are multiples of diag Lambda, or of diag M(q) in joint space, at the command's state);
* the law at every physics step (:class:`~impedance_gym.envs.impedance_arm.ImpedanceArm`);
* seeding, soft resets, divergence handling (a documented terminal penalty), rendering and the
  ``info`` contract, including ``peak_contact_force`` and the env attribute ``force_limit``.

Wrench convention in ``info`` and observations: the wrench the robot exerts on
the environment at the end effector, world frame, [N; N·m].
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.utils import EzPickle

from ..control import so3_exp, so3_log
from ..control.exceptions import InvalidGainsError, InvalidTaskArgumentError, NonFiniteError, ShapeError
from ..control.stability import DEFAULT_INERTIA_FLOOR
from . import registered_episode_steps
from .action_space import (
    DEFAULT_GAIN_RATE_LIMIT,
    ActionLayout,
    FixedGains,
    GainBounds,
    GainRateLimit,
    check_gains_mode,
)
from .blas import single_threaded_blas
from .feedback import ForceTorqueSensorFeedback, IdealFeedback, SensorRealism
from .impedance_arm import ArmControlConfig, ImpedanceArm
from .observation_layout import ObservationLayout
from .robosuite_adapter import (
    arm_binding,
    bind_arm,
    lite_substeps_supported,
    make_robosuite_env,
    policy_step,
)
from .scenes import wipe_markers
from .task_terms import in_range

CARTESIAN_FIXED = {"K": [500.0] * 3 + [50.0] * 3, "damping_ratio": 1.0, "M": [2.0] * 3 + [0.1] * 3}
"""Default fixed gains, Cartesian: K* N/m and N·m/rad, zeta, M* absolute (kg, kg·m²)."""
INERTIA_RATIO_BOUNDS = (0.75, 4.0)
"""Default ``gain_bounds["M"]`` of the arm envs: M* between 0.75 and 4 times the arm's own inertia per axis
(diag Lambda, or diag M(q) in joint space); the low end lies above the 0.6 inertia floor (``docs/physics.md``)."""
CARTESIAN_BOUNDS = {"K": ([50.0] * 3 + [5.0] * 3, [2000.0] * 3 + [200.0] * 3), "damping_ratio": (0.3, 2.0),
                    "M": INERTIA_RATIO_BOUNDS}  # fmt: skip
JOINT_FIXED = {"K": 100.0, "damping_ratio": 1.0, "M": 0.5}
JOINT_BOUNDS = {"K": (10.0, 400.0), "damping_ratio": (0.3, 2.0), "M": INERTIA_RATIO_BOUNDS}
DEFAULT_MAX_SPRING_WRENCH = (40.0, 4.0)
"""Default ``max_spring_wrench`` in Cartesian space: N per translational axis, N·m per rotational axis
(twice the largest push, 20 N and 2 N·m, the envs promise to render as the designed spring; docs/physics.md)."""
DEFAULT_MAX_SPRING_TORQUE = 40.0
"""Default ``max_spring_wrench`` in joint space, N·m per joint (a 20 N and 2 N·m push at the end effector
loads any joint of the supported arms with at most about 20 N·m; docs/physics.md)."""

WRENCH_SCALE = np.array([20.0, 20.0, 20.0, 2.0, 2.0, 2.0])
"""Observation scaling of wrenches: N and N·m that map to 1."""


def arm_observation_layout(space: str, n: int, task_dim: int) -> ObservationLayout:
    """The named slices of an arm env's observation (what :meth:`RobosuiteImpedanceEnv._observation` concatenates).

    ``position`` (3, m), ``orientation`` (6: the rotation matrix's first two columns), ``linear_velocity``
    (3, m/s), ``angular_velocity`` (3, rad/s), ``wrench`` (6: the F/T wrench / :data:`WRENCH_SCALE`),
    ``target_offset`` (virtual target minus measured pose: 6 Cartesian (m, rad), n joint (rad)),
    ``joint_position`` and ``joint_velocity`` (n each in joint space, 0 in Cartesian), ``gains`` (3 d:
    K*, zeta, M* in unit coordinates of their bounds, d = 6 or n), then ``task`` (``task_dim``).
    """
    d = 6 if space == "cartesian" else n
    joint = 0 if space == "cartesian" else n
    return ObservationLayout(
        (("position", 3), ("orientation", 6), ("linear_velocity", 3), ("angular_velocity", 3), ("wrench", 6),
         ("target_offset", d), ("joint_position", joint), ("joint_velocity", joint), ("gains", 3 * d),
         ("task", task_dim))
    )  # fmt: skip


def spring_wrench_bound(value: object, space: str, n: int) -> np.ndarray | None:
    """The per-axis spring bound a ``max_spring_wrench`` argument gives: (6,) N and N·m (Cartesian) or (n,) N·m
    (joint), or None for None (no bound).

    Cartesian takes a ``(force, torque)`` pair of scalars or a 6-vector; joint space a scalar or an n-vector.

    Raises:
        ShapeError: ``"max_spring_wrench must have shape (2,) or (6,), got (3,)"`` (joint: ``"() or (7,)"``).
        NonFiniteError: ``"max_spring_wrench must be finite, got NaN or inf"`` (None disables the bound).
        InvalidGainsError: ``"max_spring_wrench must be positive, got 0 on axis 0"``.
    """
    if value is None:
        return None
    array = np.array(value, dtype=np.float64)
    if space == "cartesian":
        if array.shape == (2,):
            array = np.repeat(array, 3)
        elif array.shape != (6,):
            raise ShapeError("max_spring_wrench", "(2,) or (6,)", array.shape)
    else:
        if array.ndim == 0:
            array = np.full(n, float(array))
        elif array.shape != (n,):
            raise ShapeError("max_spring_wrench", f"() or ({n},)", array.shape)
    if not np.isfinite(array).all():
        raise NonFiniteError("max_spring_wrench")
    if (array <= 0).any():
        i = int(np.flatnonzero(array <= 0)[0])
        raise InvalidGainsError(f"max_spring_wrench must be positive, got {array[i]:.6g} on axis {i}")
    array.setflags(write=False)
    return array


def _quat_wxyz(rotation: np.ndarray) -> np.ndarray:
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, rotation.reshape(9))
    return quat


class UnsupportedSpaceError(InvalidTaskArgumentError):
    """A control space the task does not support (its ``spaces``): raised before anything is built."""


class RobosuiteImpedanceEnv(gym.Env, EzPickle):
    """A robosuite arm driven by the impedance law; subclasses define the task.

    Args:
        robot: robosuite robot name.
        space: ``"cartesian"`` or ``"joint"`` impedance.
        gains: ``"fixed"``, ``"variable_k"``, ``"variable_kd"`` or ``"variable_full"``.
        model: ``"mujoco"`` or ``"pinocchio"`` model portion.
        ext_force_source: ``"ft_sensor"``, ``"ideal"`` or ``"none"``.
        fixed_gains: ``{"K", "damping_ratio", "M"}``, scalars or per-axis vectors; missing keys keep defaults.
        gain_bounds: same keys, each a ``(low, high)`` pair.
        gain_rate_limit: the largest change per policy step of the gains the policy sets, from the gains
            in force: ``{"K": max |ln K* change|, "damping_ratio": max |zeta change|, "M": max |ln M* change|}``
            (scalars or per-axis; a missing key keeps its default, a key set to None has no limit);
            ``"default"``: :data:`~impedance_gym.envs.action_space.DEFAULT_GAIN_RATE_LIMIT` (K* and M* at
            most double or halve, zeta moves at most 0.5); None: no limit. ``info["K"]``, ``["B"]`` and
            ``["M"]`` are the limited gains in force (``docs/stability.md``).
        control_freq: policy rate, Hz (the law runs at robosuite's 500 Hz physics rate).
        render_mode: None or ``"rgb_array"``.
        sensor: F/T sensor imperfections.
        mass_scale, model_friction: model error (see :class:`ArmControlConfig`).
        armature_scale: factor on the arm joints' rotor inertia (MuJoCo ``dof_armature``) in the simulated
            robot, in [0, 1]; the model portion (mujoco or pinocchio) reads the scaled values, so model and
            plant stay consistent. ``"default"``: the task's ``default_armature_scale`` (1, robosuite's
            armature, its ``RobotModel`` default ``5 / (i + 1)`` kg·m² on joint i, except where a task says).
        passivity, tank_capacity: ``"tank"`` limits the energy gain changes inject (J);
            ``info["tank_energy"]`` then reports the tank, J (negative: a debt, energy the arm gained that no gain
            change paid for, e.g. under torque saturation; ``docs/stability.md``).
        inertia_floor: with force feedback, M* is raised to at least this fraction of the arm's
            own inertia Lambda (None: no floor; ``"default"``: the task's ``default_inertia_floor``).
            Below half of Lambda the delayed force loop chatters on stiff contact
            (:mod:`impedance_gym.control.stability`); the raised M* shows in ``info["M"]``.
        max_spring_wrench: per-axis bound on the spring's wrench at the virtual target, ``K*_i |x*_i - x_i|
            <= W_i``: Cartesian, a ``(N, N·m)`` pair or a 6-vector (world axes); joint, N·m, a scalar or
            one per joint. ``"default"``: the task's ``default_max_spring_wrench`` (Cartesian, (40 N, 4 N·m))
            or ``default_max_spring_torque`` (joint, 40 N·m); None: no bound (:func:`spring_wrench_bound`).

    ``gain_bounds["M"]`` are ratios to the arm's own inertia per axis (diag Lambda, or diag M(q) in joint
    space, at each command's state); ``fixed_gains["M"]`` is absolute (kg, kg·m²). The env attribute
    ``force_limit`` is the task's contact-force limit, N (None if it has none); ``info["peak_contact_force"]``
    is the peak over the step's physics steps of the true external force on the tool, N. A step that
    diverges (``info["sim_unstable"]``) ends the episode with reward ``worst_step_reward() * (T - t + 1)``:
    that step and every step it cuts off paid at the worst rate a stable step can (``T`` the episode
    length, ``t`` the step's index from 1). A task failure that ends the episode (:meth:`_task_failure`,
    e.g. a fragile part that breaks) is paid the same (``info["reward/<its name>"]``).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 20}

    #: robosuite task name (or registered custom task class name).
    robosuite_task: ClassVar[str] = ""
    #: extra kwargs for robosuite.make.
    robosuite_kwargs: ClassVar[Mapping[str, Any]] = {}
    #: robots the task supports (None: any robosuite arm).
    supported_robots: ClassVar[tuple[str, ...] | None] = None
    #: the task applies a force of its own at the tool (a vibrating spindle or tool), beside set_external_wrench's.
    applies_tool_force: ClassVar[bool] = False
    #: the control spaces the task supports (a task judging Cartesian tolerances has only "cartesian").
    spaces: ClassVar[tuple[str, ...]] = ("cartesian", "joint")
    #: virtual-trajectory increment per policy step at |a| = 1: metres, radians (Cartesian), radians (joint).
    trajectory_scale: ClassVar[tuple[float, float]] = (0.02, 0.1)
    joint_trajectory_scale: ClassVar[float] = 0.05
    #: the task's ``max_spring_wrench`` defaults: Cartesian (N, N·m) per axis, joint N·m per joint.
    default_max_spring_wrench: ClassVar[tuple[float, float]] = DEFAULT_MAX_SPRING_WRENCH
    default_max_spring_torque: ClassVar[float] = DEFAULT_MAX_SPRING_TORQUE
    #: the episode length of a class no registration row names, when ``gym.make`` applied no time limit.
    unregistered_episode_steps: ClassVar[int] = 100
    #: the task's contact-force limit, N (None: it has none); tasks with a limit set it per instance.
    force_limit: float | None = None
    #: gripper action held every step (robosuite's -1 open .. 1 closed), None if the gripper has no dof.
    gripper_action: ClassVar[float] = 0.0
    camera_name: ClassVar[str] = "frontview"
    #: the task's ``armature_scale`` default (1: robosuite's rotor inertia, unchanged).
    default_armature_scale: ClassVar[float] = 1.0
    #: the task's inertia floor (see the ``inertia_floor`` argument).
    default_inertia_floor: ClassVar[float | None] = DEFAULT_INERTIA_FLOOR

    def __init__(
        self,
        robot: str = "Panda",
        space: str = "cartesian",
        gains: str = "variable_kd",
        model: str = "mujoco",
        ext_force_source: str = "ft_sensor",
        fixed_gains: Mapping[str, Any] | None = None,
        gain_bounds: Mapping[str, Any] | None = None,
        control_freq: float = 20.0,
        render_mode: str | None = None,
        sensor: SensorRealism | None = None,
        mass_scale: float = 1.0,
        armature_scale: float | str = "default",
        model_friction: bool = True,
        passivity: str = "none",
        tank_capacity: float = 0.5,
        inertia_floor: float | str | None = "default",
        gain_rate_limit: Mapping[str, Any] | str | None = "default",
        max_spring_wrench: Any = "default",
        **task_kwargs: Any,
    ) -> None:
        if space in ("cartesian", "joint") and space not in self.spaces:  # other values: the arm's own error
            raise UnsupportedSpaceError(f"{type(self).__name__} judges Cartesian tolerances: space must be one of "
                                        f"{list(self.spaces)}, got {space!r}")  # fmt: skip
        EzPickle.__init__(self, robot=robot, space=space, gains=gains, model=model,
                          ext_force_source=ext_force_source, fixed_gains=fixed_gains, gain_bounds=gain_bounds,
                          control_freq=control_freq, render_mode=render_mode, sensor=sensor, mass_scale=mass_scale,
                          armature_scale=armature_scale, model_friction=model_friction, passivity=passivity,
                          tank_capacity=tank_capacity, inertia_floor=inertia_floor, gain_rate_limit=gain_rate_limit,
                          max_spring_wrench=max_spring_wrench, **task_kwargs)  # fmt: skip
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if self.supported_robots is not None and robot not in self.supported_robots:
            raise ValueError(
                f"robot must be one of {list(self.supported_robots)} for {type(self).__name__}, got {robot!r}"
            )
        if not (np.isfinite(control_freq) and 0 < control_freq <= 500):
            raise ValueError(f"control_freq must be in (0, 500] Hz, got {control_freq!r}")
        check_gains_mode(gains)
        if isinstance(gain_rate_limit, str) and gain_rate_limit != "default":
            raise ValueError(f"gain_rate_limit must be a dict, 'default' or None, got {gain_rate_limit!r}")
        config = ArmControlConfig(
            space=space, model=model, ext_force_source=ext_force_source, sensor=sensor or SensorRealism(),
            mass_scale=mass_scale, model_friction=model_friction, passivity=passivity, tank_capacity=tank_capacity,
            inertia_floor=self.default_inertia_floor if inertia_floor == "default" else inertia_floor,
        )  # fmt: skip
        default_spring = isinstance(max_spring_wrench, str) and max_spring_wrench == "default"
        if isinstance(max_spring_wrench, str) and not default_spring:
            raise ValueError(f"max_spring_wrench must be 'default', None or numbers, got {max_spring_wrench!r}")
        if space == "cartesian" and not default_spring:  # joint space needs n: checked after the build
            spring_wrench_bound(max_spring_wrench, space, 0)
        if armature_scale == "default":
            armature_scale = self.default_armature_scale
        armature_scale = in_range("armature_scale", armature_scale, 0.0, 1.0)
        self._configure_task(**task_kwargs)  # validates task kwargs before the costly build
        self.render_mode = render_mode
        self.space_name = space
        self.control_freq = float(control_freq)
        self.metadata = {**self.metadata, "render_fps": round(control_freq)}
        self.sim_env = make_robosuite_env(
            self.robosuite_task, robot=robot, control_freq=control_freq,
            has_offscreen_renderer=render_mode == "rgb_array", **self.robosuite_kwargs,
        )  # fmt: skip
        for name in list(self.sim_env._observables):  # we read the sim directly; robosuite's 500 Hz sampling is waste
            self.sim_env.modify_observable(name, "enabled", False)
        from robosuite.environments.manipulation.wipe import Wipe  # after robosuite_adapter chose MUJOCO_GL

        if isinstance(self.sim_env, Wipe):  # its per-step marker bookkeeping, compiled (scenes/wipe_markers.py)
            wipe_markers.install(self.sim_env)
        self.sim_env.reset()
        self.model = self.sim_env.sim.model._model
        self.data = self.sim_env.sim.data._data
        self.armature_scale = armature_scale
        binding = arm_binding(self.sim_env)
        if armature_scale != 1.0:  # before the arm's model portion reads dof_armature (hard_reset=False keeps it)
            self.model.dof_armature[self.model.jnt_dofadr[list(binding.joint_ids)]] *= armature_scale
        self.arm = ImpedanceArm(self.model, self.data, binding, config, 1.0 / control_freq)
        self._bind_arm()
        n = self.arm.n
        if default_spring:
            max_spring_wrench = (
                self.default_max_spring_wrench if space == "cartesian" else self.default_max_spring_torque
            )
        try:
            self.max_spring_wrench = spring_wrench_bound(max_spring_wrench, space, n)
        except ValueError:
            self.close()
            raise
        self._episode_steps: int | None = None
        gain_dim = 6 if space == "cartesian" else n
        fixed_default, bounds_default = (
            (CARTESIAN_FIXED, CARTESIAN_BOUNDS) if space == "cartesian" else (JOINT_FIXED, JOINT_BOUNDS)
        )
        self.layout = ActionLayout(
            trajectory_dim=6 if space == "cartesian" else n,
            bounds=GainBounds.from_mapping(gain_bounds, GainBounds(gain_dim, **bounds_default)),
            fixed=FixedGains.from_mapping(fixed_gains, FixedGains(gain_dim, **fixed_default)),
            mode=gains,
            rate_limit=GainRateLimit.from_mapping(
                {} if gain_rate_limit == "default" else gain_rate_limit, gain_dim, DEFAULT_GAIN_RATE_LIMIT
            ),
        )
        self.action_space = self.layout.space()
        self._ft_report = (
            self.arm.feedback
            if isinstance(self.arm.feedback, ForceTorqueSensorFeedback)
            else ForceTorqueSensorFeedback(
                self.model,
                self.data,
                self.arm.binding.force_sensor_id,
                self.arm.binding.torque_sensor_id,
                config.sensor,
            )
        )
        self._truth = IdealFeedback(self.model, self.data, self.arm.tool_body_ids)
        self._gripper_dim = self.sim_env.action_dim
        self._reset_task()
        self._start_episode()
        obs = self._observation()
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=obs.shape, dtype=np.float32)
        base = arm_observation_layout(space, n, 0).size
        #: the observation's named slices (:func:`arm_observation_layout`; the task's part is ``"task"``).
        self.observation_layout = arm_observation_layout(space, n, obs.shape[0] - base)

    # -- task hooks ------------------------------------------------------------------------------
    @property
    def task_observation_layout(self) -> ObservationLayout:
        """Named entries of the task's part of the observation (``obs[observation_layout["task"]]``)."""
        return ObservationLayout((("task", self.observation_layout.size - self.observation_layout["task"].start),))

    def _configure_task(self, **task_kwargs: Any) -> None:
        """Take the task's own keyword arguments (unknown ones must raise TypeError)."""
        if task_kwargs:
            raise TypeError(f"{type(self).__name__} got unexpected keyword arguments {sorted(task_kwargs)}")

    def _reset_task(self) -> None:
        """Randomise the task with ``self.np_random`` after the simulation reset."""

    def _task_observation(self) -> np.ndarray:
        """Task-specific observation entries, float64 (k,)."""
        return np.zeros(0)

    def _reward_terms(self) -> dict[str, float]:
        """Weighted reward terms of the step just taken: name -> contribution (they sum to the reward)."""
        return {}

    def _is_success(self) -> bool:
        return False

    def _task_failure(self) -> str | None:
        """After a stable step: the name of a failure that ends the episode (a broken part), or None. A failing
        step is terminated and paid :meth:`divergence_penalty` (as ``info["reward/<name>"]``): the worst rate a
        stable step can earn, for it and every step it cuts off, so failing never pays better than going on."""
        return None

    def _task_info(self) -> dict[str, Any]:
        return {}

    # -- gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        # robosuite draws its own randomisation from sim_env.rng; tie it to ours.
        self.sim_env.rng.bit_generator.state = np.random.default_rng(self.np_random.integers(2**63)).bit_generator.state
        for sensor in (self._ft_report, self.arm.feedback):
            if isinstance(sensor, ForceTorqueSensorFeedback):
                sensor.rng = self.np_random
        with single_threaded_blas():
            self.sim_env.reset()
            self._bind_arm()
            self._reset_task()
            self._start_episode()
            return self._observation(), self._info(reward_terms={}, unstable=False)

    def _bind_arm(self) -> None:
        """Attach the law to the controllers robosuite built at its last reset; choose the step loop."""
        bind_arm(self.sim_env, self.arm)
        # robosuite's loop costs more than the law per physics step; policy_step skips it where it may.
        self._lite_arm = self.arm if lite_substeps_supported(self.sim_env, self.arm) else None

    def _start_episode(self) -> None:
        self.arm.reset()  # runs mj_forward, then holds the current pose
        self._hold_with_fixed_gains()
        self._warnings = int(self.data.warning.number.sum())
        self.elapsed_steps = 0
        self._inertia_scale = self._own_inertia_diagonal()
        self._last_ee_wrench = self._measure_wrench()

    @property
    def episode_steps(self) -> int:
        """T, the episode length in policy steps: the time limit ``gym.make`` applied (``max_episode_steps``,
        registered or overridden; set by :class:`~impedance_gym.envs.episode_length.EpisodeLength`), else
        :attr:`default_episode_steps`. The time-fraction observation and the divergence penalty use it."""
        return self._episode_steps or self.default_episode_steps

    @property
    def default_episode_steps(self) -> int:
        """The registration's ``max_episode_steps`` for this class (:data:`impedance_gym.envs.ENVIRONMENTS`), or
        ``unregistered_episode_steps`` for a class no row names."""
        return registered_episode_steps(type(self)) or self.unregistered_episode_steps

    def set_episode_steps(self, steps: int | None) -> None:
        """Set :attr:`episode_steps` (None: back to ``default_episode_steps``); takes effect at the next reset
        for what a reset draws (Reach's path)."""
        if steps is not None and (isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1):
            raise ValueError(f"episode steps must be a positive integer or None, got {steps!r}")
        self._episode_steps = None if steps is None else int(steps)

    def worst_step_reward(self) -> float:
        """A lower bound on one stable step's reward (each task derives it from its reward terms' bounds)."""
        return 0.0  # the base class pays nothing

    def divergence_penalty(self) -> float:
        """The reward of a diverging step: :meth:`worst_step_reward` for it and every step it cuts off."""
        remaining = max(1, self.episode_steps - self.elapsed_steps + 1)
        return 0.0 + self.worst_step_reward() * remaining  # 0.0 +: no -0.0

    def _own_inertia_diagonal(self) -> np.ndarray:
        """diag Lambda (Cartesian) or diag M(q) (joint) at the current state: what ``gain_bounds["M"]`` scale."""
        return np.diag(self.arm.own_inertia()).copy()

    def _measure_wrench(self) -> np.ndarray:
        """The F/T report of the wrench the robot exerts (world frame, at the end effector), fresh."""
        position = self.data.site_xpos[self.arm.site_id]
        arm = self.arm
        return self._ft_report.measure(position.copy()) if self._ft_report is not arm.feedback else arm.wrench_feedback

    def _hold_with_fixed_gains(self) -> None:
        target = self.arm.target
        goal = (target.position, target.rotation) if self.space_name == "cartesian" else target.position
        self.arm.command(goal, self.layout.fixed.gains)

    def step(self, action: np.ndarray):
        # raises ValueError before anything changes; M* relative to the arm's inertia at this state
        decoded = self.layout.decode(action, self.gains_in_force(), self._inertia_scale)
        with single_threaded_blas():  # the law and the inertia floor solve 6x6 and 7x7 systems
            return self._step(decoded)

    def _step(self, decoded):
        self.arm.command(self._goal(decoded.trajectory), decoded.gains, self.max_spring_wrench)
        gripper = np.full(self._gripper_dim, self.gripper_action)
        unstable = False
        try:
            policy_step(self.sim_env, gripper, self._lite_arm)
        except (mujoco.FatalError, FloatingPointError):  # real simulation failures only: our bugs propagate
            unstable = True
        d = self.data
        unstable = unstable or not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all())
        if not unstable:
            # Observations, rewards, the next goal and the inertia floor read the state the step ended in:
            # MuJoCo's position and velocity stages are otherwise one physics step stale after mj_step2.
            # (mj_step1 recomputes both: the simulation itself is unchanged.)
            mujoco.mj_fwdPosition(self.model, d)
            mujoco.mj_fwdVelocity(self.model, d)
        self.arm.record_contact_force()  # the step's last physics step
        warnings = int(d.warning.number.sum())
        unstable = unstable or self.arm.unstable or warnings > self._warnings
        self._warnings = warnings
        self.elapsed_steps += 1
        self._last_ee_wrench = self._measure_wrench()  # fresh, also on a diverged step
        failure = None if unstable else self._task_failure()
        if unstable:
            terms: dict[str, float] = {"diverged": self.divergence_penalty()}
        elif failure is not None:  # the task ends as a failure: paid as a divergence, never better than going on
            self._inertia_scale = self._own_inertia_diagonal()
            terms = {failure: self.divergence_penalty()}
        else:
            self._inertia_scale = self._own_inertia_diagonal()
            terms = self._reward_terms()
        reward = float(sum(terms.values()))
        obs = self._observation() if not unstable else np.zeros(self.observation_space.shape, np.float32)
        return obs, reward, unstable or failure is not None, False, self._info(terms, unstable)

    def _goal(self, unit: np.ndarray):
        """The next virtual-trajectory goal: the scaled increment from where the trajectory is (the arm then
        keeps it within the spring bound of the measured pose)."""
        start = self.arm.next_segment_start()
        if self.space_name == "cartesian":
            scale_p, scale_r = self.trajectory_scale
            return start.position + scale_p * unit[:3], so3_exp(scale_r * unit[3:]) @ start.rotation
        return start.position + self.joint_trajectory_scale * unit

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        frame = self.sim_env.sim.render(width=320, height=240, camera_name=self.camera_name)
        return np.ascontiguousarray(frame[::-1])

    def close(self) -> None:
        if getattr(self, "sim_env", None) is not None:
            self.sim_env.close()
            self.sim_env = None

    # -- external perturbation -------------------------------------------------------------------
    def set_external_wrench(self, wrench: np.ndarray | None) -> None:
        """Apply a persistent world-frame wrench [N; N·m] at the end effector, beyond the F/T sensor; None clears it.

        Raises:
            ValueError: not shape (6,) or not finite (nothing is changed).
        """
        self.arm.set_external_wrench(wrench)

    # -- observation and info --------------------------------------------------------------------
    def _ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        d = self.data
        return d.site_xpos[self.arm.site_id].copy(), d.site_xmat[self.arm.site_id].reshape(3, 3).copy()

    def _observation(self) -> np.ndarray:
        d, arm = self.data, self.arm
        position, rotation = self._ee_pose()
        twist = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_SITE, arm.site_id, twist, 0)
        target = arm.target
        if self.space_name == "cartesian":
            offset = np.concatenate((target.position - position, so3_log(target.rotation @ rotation.T)))
            joint = np.zeros(0)
        else:
            offset = target.position - d.qpos[arm.qpos_ids]
            joint = np.concatenate((d.qpos[arm.qpos_ids], d.qvel[arm.dof_ids]))
        parts = (
            position,
            rotation[:, :2].T.reshape(6),  # continuous 6-D orientation
            twist[3:],  # linear velocity (objectVelocity gives [angular; linear])
            twist[:3],
            self._last_ee_wrench / WRENCH_SCALE,
            offset,
            joint,
            self.layout.normalised_gains(self.gains_in_force(), self._inertia_scale),
            self._task_observation(),
        )
        return np.concatenate(parts).astype(np.float32)

    @property
    def inertia_scale(self) -> np.ndarray:
        """What ``gain_bounds["M"]`` are multiples of now: diag Lambda (6,) kg and kg·m², or diag M(q) (n,) kg·m²,
        at the state the last step (or reset) ended in; the next action's M* ratio multiplies it."""
        return self._inertia_scale.copy()

    def gains_in_force(self) -> dict[str, np.ndarray]:
        """Per-axis K*, zeta and M* the arm uses now (M* may have been raised to the inertia floor); read-only
        arrays (the step's decode and observation both read them: computed once per gains)."""
        gains = self.arm.gains
        cached = getattr(self, "_gains_in_force", None)
        if cached is None or cached[0] is not gains:  # ImpedanceGains are immutable: identity is the key
            values = _per_axis_gains(gains)
            for value in values.values():
                value.setflags(write=False)
            cached = self._gains_in_force = (gains, values)
        return dict(cached[1])

    def fixed_gains_in_force(self) -> dict[str, np.ndarray]:
        """Per-axis K*, zeta and M* of ``fixed_gains`` raised to the inertia floor at this state: what an env of
        the same kwargs in ``gains="fixed"`` would apply now (before any energy tank)."""
        return _per_axis_gains(self.arm.inertia_floored(self.layout.fixed.gains))

    def _info(self, reward_terms: Mapping[str, float], unstable: bool) -> dict[str, Any]:
        d, arm = self.data, self.arm
        position, rotation = self._ee_pose()
        gains = arm.gains
        info: dict[str, Any] = {
            "ee_pos": position,
            "ee_quat": _quat_wxyz(rotation),
            "ee_wrench": np.array(self._last_ee_wrench),
            "contact_wrench": self._truth.measure(position),
            "peak_contact_force": float(arm.peak_contact_force),
            "K": np.diag(gains.stiffness).copy(),  # in force: M* may be raised to the inertia floor
            "B": np.diag(gains.damping).copy(),
            "M": np.diag(gains.inertia).copy(),
            "tau_cmd": arm.tau_cmd.copy(),
            "torque_clipped_fraction": arm.clipped_steps / max(1, arm.substep),
            "is_success": bool(not unstable and self._is_success()),
            "sim_unstable": bool(unstable),
        }
        if arm.tank is not None:
            info["tank_energy"] = arm.tank.energy
        if self.space_name == "joint":
            info["q"] = d.qpos[arm.qpos_ids].copy()
            info["qd"] = d.qvel[arm.dof_ids].copy()
        for name, value in reward_terms.items():
            info[f"reward/{name}"] = float(value)
        info.update(self._task_info())
        return info


def _per_axis_gains(gains) -> dict[str, np.ndarray]:
    return {"K": np.diag(gains.stiffness), "damping_ratio": gains.damping_ratio, "M": np.diag(gains.inertia)}
