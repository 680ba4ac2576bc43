"""The impedance law bound to one simulated arm: what runs at every physics step.

:class:`ImpedanceArm` reads the arm's state from MuJoCo, evaluates the model
portion (``mujoco``, ``pinocchio`` or a perturbed model), the external-wrench
feedback and the interpolated virtual trajectory, calls the pure law in
:mod:`impedance_gym.control`, and clips the torques to the actuator range.
It knows nothing of robosuite; :mod:`impedance_gym.envs.robosuite_adapter`
plugs it into robosuite's controller stack.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Literal, Protocol

import mujoco
import numpy as np

from ..control import (
    CartesianTarget,
    ImpedanceGains,
    JointTarget,
    NonFiniteError,
    NullSpacePosture,
    cartesian_impedance_torque,
    joint_impedance_torque,
    operational_space_inertia,
    pose_error,
)
from ..control.law import check_cartesian_shapes
from ..control.passivity import (
    DEBT_DAMPING_RATIO,
    EnergyTank,
    impedance_energy,
    passive_saturation,
    with_damping_ratio_at_least,
)
from ..control.so3 import cross3, so3_exp, so3_log
from ..control.stability import DEFAULT_INERTIA_FLOOR, apply_inertia_floor
from ..control.trajectory import CartesianSegment, JointSegment
from ..control.validation import as_array
from . import law_kernel
from .dynamics.mujoco_model import MujocoArmModel, PerturbedArmModel
from .feedback import (
    ForceTorqueSensorFeedback,
    IdealFeedback,
    NoFeedback,
    SensorRealism,
    subtree_body_ids,
)
from .law_kernel import OK, cartesian_torque

Space = Literal["cartesian", "joint"]
ModelSource = Literal["mujoco", "pinocchio"]
ExtForceSource = Literal["ft_sensor", "ideal", "none"]
Passivity = Literal["none", "tank"]

SPACES = ("cartesian", "joint")
MODEL_SOURCES = ("mujoco", "pinocchio")
EXT_FORCE_SOURCES = ("ft_sensor", "ideal", "none")
PASSIVITY_MODES = ("none", "tank")


def _check_choice(name: str, value: str, choices: Sequence[str]) -> None:
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")


@dataclasses.dataclass(frozen=True)
class ArmControlConfig:
    """How the law is wired to the arm.

    Attributes:
        space: ``"cartesian"`` (6-D end-effector impedance) or ``"joint"``.
        model: source of the model portion, ``"mujoco"`` (exact) or ``"pinocchio"``.
        ext_force_source: ``"ft_sensor"``, ``"ideal"`` or ``"none"``.
        mass_scale: factor on the model's link masses and inertias (1.0 = correct model).
        model_friction: False leaves joint friction and damping out of the model.
        sensor: F/T sensor imperfections (used by ``"ft_sensor"``).
        posture_stiffness: null-space posture gain kp, 1/s² (Cartesian only).
        posture_damping: null-space posture gain kd, 1/s (Cartesian only).
        inertia_floor: with force feedback, M* is raised at each command to at least this
            fraction of the arm's own inertia (Lambda, or M(q) in joint space); below half of it
            the delayed force loop is unstable against stiff contact (see
            :mod:`impedance_gym.control.stability`). None disables the floor.
        passivity: ``"tank"`` bounds the energy that gain changes inject with an energy tank that observes,
            at every physics step, what the loop really loses
            (:mod:`impedance_gym.control.passivity`); ``"none"`` lets gains change freely.
        tank_capacity: the tank's capacity, J (it starts half full).
    """

    space: Space = "cartesian"
    model: ModelSource = "mujoco"
    ext_force_source: ExtForceSource = "ft_sensor"
    mass_scale: float = 1.0
    model_friction: bool = True
    sensor: SensorRealism = dataclasses.field(default_factory=SensorRealism)
    posture_stiffness: float = 25.0
    posture_damping: float = 10.0
    inertia_floor: float | None = DEFAULT_INERTIA_FLOOR
    passivity: Passivity = "none"
    tank_capacity: float = 0.5

    def __post_init__(self) -> None:
        _check_choice("space", self.space, SPACES)
        _check_choice("model", self.model, MODEL_SOURCES)
        _check_choice("ext_force_source", self.ext_force_source, EXT_FORCE_SOURCES)
        if not (np.isfinite(self.mass_scale) and self.mass_scale > 0):
            raise ValueError(f"mass_scale must be positive and finite, got {self.mass_scale!r}")
        if self.posture_stiffness < 0 or self.posture_damping < 0:
            raise ValueError("posture gains must be non-negative")
        _check_choice("passivity", self.passivity, PASSIVITY_MODES)
        if not (np.isfinite(self.tank_capacity) and self.tank_capacity > 0):
            raise ValueError(f"tank_capacity must be positive and finite, got {self.tank_capacity!r}")
        if self.inertia_floor is not None and not 0.0 < self.inertia_floor <= 1.0:
            raise ValueError(f"inertia_floor must be in (0, 1] or None, got {self.inertia_floor!r}")


@dataclasses.dataclass(frozen=True)
class ArmBinding:
    """Where one arm lives in a compiled MuJoCo model (all ids are MuJoCo ids).

    Attributes:
        joint_ids: the arm's hinge joints, base to tip.
        actuator_ids: one torque actuator per joint, same order.
        site_id: the end-effector site (the impedance point).
        force_sensor_id, torque_sensor_id: the wrist F/T sensor.
    """

    joint_ids: tuple[int, ...]
    actuator_ids: tuple[int, ...]
    site_id: int
    force_sensor_id: int
    torque_sensor_id: int


class ImpedanceArm:
    """The seed's law driving one arm, one physics step at a time.

    Call :meth:`reset` after the simulation state is set, :meth:`command` at
    each policy step, and :meth:`compute_torque` at each physics step after
    MuJoCo's position and velocity stages (``mj_step1``).

    Args:
        model, data: the simulation.
        binding: the arm's ids.
        config: the wiring.
        control_period: seconds per policy step (one virtual-trajectory segment).
        rng: generator for sensor noise.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        binding: ArmBinding,
        config: ArmControlConfig,
        control_period: float,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.model, self.data, self.binding, self.config = model, data, binding, config
        self.control_period = float(control_period)
        self.dt = float(model.opt.timestep)
        joint_ids = np.asarray(binding.joint_ids, dtype=np.intp)
        self.qpos_ids = model.jnt_qposadr[joint_ids]
        self.dof_ids = model.jnt_dofadr[joint_ids]
        self.n = len(joint_ids)
        self.actuator_ids = np.asarray(binding.actuator_ids, dtype=np.intp)
        self.torque_low = model.actuator_ctrlrange[self.actuator_ids, 0].copy()
        self.torque_high = model.actuator_ctrlrange[self.actuator_ids, 1].copy()
        self.site_id = binding.site_id
        self.dynamics = self._build_dynamics()
        sensor_body = int(model.site_bodyid[model.sensor_objid[binding.force_sensor_id]])
        self.tool_body_id = sensor_body
        self.tool_body_ids = subtree_body_ids(model, sensor_body)
        self.feedback = self._build_feedback(rng)
        self.gain_dim = 6 if config.space == "cartesian" else self.n
        self.gains = ImpedanceGains.from_diagonal(
            np.r_[np.full(3, 500.0), np.full(3, 50.0)] if config.space == "cartesian" else np.full(self.n, 100.0),
            1.0,
            np.r_[np.full(3, 2.0), np.full(3, 0.2)] if config.space == "cartesian" else np.full(self.n, 1.0),
        )
        self.external_wrench: np.ndarray | None = None  # what the next physics step applies: user's + profile's
        self.user_wrench: np.ndarray | None = None  # set_external_wrench's
        self._wrench_profile: Callable[[float], np.ndarray] | None = None
        self._compiled_profile = None  # set_external_wrench_profile's ``compiled``
        self.tank = EnergyTank(config.tank_capacity) if config.passivity == "tank" else None
        # Read at every physics step: views and flags fetched once (MjData attribute lookups are not free).
        self._cartesian = config.space == "cartesian"
        self._qpos, self._qvel = data.qpos, data.qvel
        self._qpos_index, self._dof_index = _as_slice(self.qpos_ids), _as_slice(self.dof_ids)
        self._actuator_index = _as_slice(self.actuator_ids)
        self._compiled = _CompiledStep.build(self)
        self.reset()

    # -- construction ---------------------------------------------------------------------------
    def _build_dynamics(self) -> MujocoArmModel | PerturbedArmModel:
        config = self.config
        if config.model == "mujoco":
            base = MujocoArmModel(self.model, self.data, self.dof_ids, self.site_id)
        else:
            from .dynamics.pinocchio_model import build_pinocchio_model

            base = build_pinocchio_model(self.model, self.binding.joint_ids, self.site_id, self.data)
        if config.mass_scale == 1.0 and config.model_friction:
            return base
        return PerturbedArmModel(base, config.mass_scale, config.model_friction)

    def _build_feedback(self, rng: np.random.Generator | None):
        source = self.config.ext_force_source
        if source == "none":
            return NoFeedback()
        if source == "ideal":
            return IdealFeedback(self.model, self.data, self.tool_body_ids)
        return ForceTorqueSensorFeedback(
            self.model,
            self.data,
            self.binding.force_sensor_id,
            self.binding.torque_sensor_id,
            self.config.sensor,
            rng,
        )

    # -- episode --------------------------------------------------------------------------------
    def reset(self) -> None:
        """Hold the current pose: the virtual trajectory starts where the arm is, at rest."""
        self._terms_cache = self._lambda_cache = self._start_cache = None  # a reset may also change the model
        mujoco.mj_forward(self.model, self.data)
        q = self.data.qpos[self.qpos_ids].copy()
        self.posture = NullSpacePosture(
            q.copy(), np.full(self.n, self.config.posture_stiffness), np.full(self.n, self.config.posture_damping)
        )
        position = self.data.site_xpos[self.site_id].copy()
        rotation = self.data.site_xmat[self.site_id].reshape(3, 3).copy()
        if self.config.space == "cartesian":
            self.segment: CartesianSegment | JointSegment = CartesianSegment(
                position, rotation, position, rotation, self.control_period
            )
        else:
            self.segment = JointSegment(q, q, self.control_period)
        self.substep = 0
        self.feedback.reset()
        if self.tank is not None:
            self.tank.reset()
        # The tank's observer: (V, e) at the last booked instant and the feedback the law used since, (d,).
        self._observed: tuple[float, np.ndarray] | None = None
        self._port = np.zeros(self.gain_dim)
        self._wrench_profile = self._compiled_profile = None
        self.set_external_wrench(None)
        self.set_external_joint_torque(None)
        self.unstable = False
        self.tau_cmd = np.zeros(self.n)
        self.tau_applied = np.zeros(self.n)
        self.wrench_feedback = np.zeros(6)
        self.clipped_steps = 0
        self.peak_contact_force = 0.0
        self._contact_force_sum, self._contact_force_count = 0.0, 0
        self._target_at: tuple[CartesianSegment | JointSegment, float] = (self.segment, 0.0)
        self._target: CartesianTarget | JointTarget | None = None

    @property
    def target(self) -> CartesianTarget | JointTarget:
        """The virtual-trajectory sample the law used at the last physics step (after :meth:`reset`,
        the hold pose). Sampled when first asked for: the compiled law samples its own."""
        if self._target is None:
            segment, elapsed = self._target_at
            self._target = segment.sample(elapsed)
        return self._target

    @property
    def target_position(self) -> np.ndarray:
        """``target.position``, sampled alone when the target has not been (a per-physics-step reader's cost)."""
        if self._target is None and isinstance(self._target_at[0], CartesianSegment):
            segment, elapsed = self._target_at
            return segment.sample_position(elapsed)
        return self.target.position

    def command(
        self,
        goal: np.ndarray | tuple[np.ndarray, np.ndarray],
        gains: ImpedanceGains | None = None,
        max_spring_wrench: np.ndarray | None = None,
    ) -> None:
        """Start a new virtual-trajectory segment towards ``goal`` and switch to ``gains``.

        The gains in force may differ from ``gains``: M* is raised to the inertia floor,
        the energy tank (``passivity="tank"``) scales back changes it cannot pay for, and while it is in debt
        (the loop gained energy no gain change paid for, e.g. under torque saturation) after any gain change was
        asked of it, the damping ratio is raised to at least
        :data:`~impedance_gym.control.passivity.DEBT_DAMPING_RATIO` and saturated torques feed the designed loop
        no energy (:func:`~impedance_gym.control.passivity.passive_saturation`); the floor holds after the tank.

        Args:
            goal: joint space, q* at the segment's end, shape (n,), rad; Cartesian,
                a ``(position (3,), rotation (3, 3))`` pair in the world frame.
            gains: the impedance for this policy step; None keeps the current one.
            max_spring_wrench: per-axis bound on the spring's wrench ``K* (x* - x)`` at the goal
                (Cartesian (6,): N and N·m on world x, y, z then about x, y, z; joint (n,): N·m), or
                None for no bound. The goal is moved, per axis, to within ``W_i / K*_i`` of the
                measured pose (K* the stiffness in force after this command; an axis with K* = 0
                is not bounded), so the bound holds whatever the gains.

        Raises:
            ValueError: a goal or gains of the wrong shape, or not finite (nothing changes).
        """
        if self.config.space == "cartesian":
            position, rotation = goal
            goal = (as_array("goal position", position, (3,)), as_array("goal rotation", rotation, (3, 3)))
        else:
            goal = as_array("goal", goal, (self.n,))
        if gains is not None and gains.dim != self.gain_dim:
            raise ValueError(f"gains must have {self.gain_dim} axes, got {gains.dim}")
        start = self.next_segment_start()
        if gains is not None:
            self.gains = self._admitted_gains(gains, start)
        if max_spring_wrench is not None:
            goal = self._bounded_goal(goal, max_spring_wrench)
        if self.config.space == "cartesian":
            self.segment = CartesianSegment(
                start.position, start.rotation, goal[0], goal[1], self.control_period, start.twist
            )
        else:
            self.segment = JointSegment(start.position, goal, self.control_period, start.velocity)
        self.substep = 0
        self.clipped_steps = 0
        self.peak_contact_force = 0.0
        self._contact_force_sum, self._contact_force_count = 0.0, 0

    def offset_bound(self, max_spring_wrench: np.ndarray) -> np.ndarray:
        """``W_i / K*_i`` per axis with the stiffness in force (inf where K*_i = 0): m, rad (or rad per joint)."""
        stiffness = np.diag(self.gains.stiffness)
        with np.errstate(divide="ignore"):
            return np.where(stiffness > 0, max_spring_wrench / np.where(stiffness > 0, stiffness, 1.0), np.inf)

    def _bounded_goal(self, goal, max_spring_wrench: np.ndarray):
        """``goal`` moved per axis to within :meth:`offset_bound` of the measured pose (world frame)."""
        bound = self.offset_bound(max_spring_wrench)
        d = self.data
        if self.config.space == "cartesian":
            position = d.site_xpos[self.site_id]
            rotation = d.site_xmat[self.site_id].reshape(3, 3)
            goal_p = position + np.clip(goal[0] - position, -bound[:3], bound[:3])
            offset = so3_log(goal[1] @ rotation.T)  # the spring's rotation error, world frame (law.pose_error)
            clipped = np.clip(offset, -bound[3:], bound[3:])
            goal_r = goal[1] if np.array_equal(clipped, offset) else so3_exp(clipped) @ rotation
            return goal_p, goal_r
        q = d.qpos[self.qpos_ids]
        return q + np.clip(goal - q, -bound, bound)

    def own_inertia(self) -> np.ndarray:
        """The arm's own inertia at the data's state: Lambda (6, 6) in Cartesian space, M(q) (n, n) in joint
        space (kg, kg·m²), from the model portion (what the inertia floor and relative M* use)."""
        q, qd = self.data.qpos[self.qpos_ids], self.data.qvel[self.dof_ids]
        terms, kinematics = self._model_terms(q, qd)
        if self.config.space == "cartesian":
            return self._lambda(terms, kinematics).copy()
        return terms.mass_matrix.copy()

    def _model_terms(self, q: np.ndarray, qd: np.ndarray):
        """``self.dynamics.compute(q, qd)`` at the data's state, computed once per state between physics steps:
        the env reads it after a step (the inertia scale) and at the next command (the floor) at the same state.
        Keyed on the simulation time and the whole qpos and qvel (cleared at reset); the results are shared."""
        d = self.data
        cache = self._terms_cache
        if (
            cache is not None
            and cache[0] == d.time
            and np.array_equal(cache[1], d.qpos)
            and (np.array_equal(cache[2], d.qvel))
        ):
            return cache[3]
        result = self.dynamics.compute(q, qd)
        self._terms_cache = (d.time, d.qpos.copy(), d.qvel.copy(), result)
        self._lambda_cache = None
        return result

    def _lambda(self, terms, kinematics) -> np.ndarray:
        """``operational_space_inertia(M, J)`` of :meth:`_model_terms`' result, once per result (shared)."""
        cache = self._lambda_cache
        if cache is not None and cache[0] is terms:
            return cache[1]
        value = operational_space_inertia(terms.mass_matrix, kinematics.jacobian)
        self._lambda_cache = (terms, value)
        return value

    def next_segment_start(self) -> CartesianTarget | JointTarget:
        """Where the virtual trajectory would be at the next physics step: the next segment starts there,
        with that velocity (sampled once per segment and substep: the env's goal and the command both ask)."""
        cache = self._start_cache
        if cache is not None and cache[0] is self.segment and cache[1] == self.substep:
            return cache[2]
        start = self.segment.sample(self.substep * self.dt)
        self._start_cache = (self.segment, self.substep, start)
        return start

    def _floor_ratio(self) -> float | None:
        return self.config.inertia_floor if self.config.ext_force_source != "none" else None

    def _floored(self, gains: ImpedanceGains, terms, kinematics) -> ImpedanceGains:
        floor = self._floor_ratio()
        if floor is None:
            return gains
        if self.config.space == "cartesian":
            own_inertia = self._lambda(terms, kinematics)
            return apply_inertia_floor(gains, own_inertia, floor, (slice(0, 3), slice(3, 6)))
        return apply_inertia_floor(gains, terms.mass_matrix, floor)

    def inertia_floored(self, gains: ImpedanceGains) -> ImpedanceGains:
        """``gains`` raised to the inertia floor at the data's state (themselves without a floor): what the arm
        would admit of them now, before any energy tank."""
        if self._floor_ratio() is None:
            return gains
        q, qd = self.data.qpos[self.qpos_ids], self.data.qvel[self.dof_ids]
        return self._floored(gains, *self._model_terms(q, qd))

    def _admitted_gains(self, gains: ImpedanceGains, start: CartesianTarget | JointTarget) -> ImpedanceGains:
        """``gains`` raised to the inertia floor, then limited by the energy tank (each when enabled); a change the
        tank scales back is raised to the floor again (charged to the tank), and in debt (once a change was asked) B* is
        raised."""
        if self._floor_ratio() is None and self.tank is None:
            return gains
        q, qd = self.data.qpos[self.qpos_ids], self.data.qvel[self.dof_ids]
        terms, kinematics = self._model_terms(q, qd)
        cartesian = self.config.space == "cartesian"
        gains = self._floored(gains, terms, kinematics)
        if self.tank is not None:
            if cartesian:
                error, error_rate = pose_error(start, kinematics), start.twist - kinematics.jacobian @ qd
            else:
                error, error_rate = start.position - q, start.velocity - qd
            self._book(error, error_rate)  # the policy step's last physics step, with the gains it ran on
            admitted = self.tank.admit(self.gains, gains, error, error_rate)
            if admitted is not gains:  # a scaled-back M* may lie below the floor: the floor wins, and is paid for
                floored = self._floored(admitted, terms, kinematics)
                if floored is not admitted:
                    cost = impedance_energy(floored, error, error_rate) - impedance_energy(admitted, error, error_rate)
                    self.tank.book(-cost)
                gains = floored
            if self.tank.answers_for_debt:  # damping costs no stored energy and takes it out
                gains = with_damping_ratio_at_least(gains, DEBT_DAMPING_RATIO)
            self._observed = (impedance_energy(gains, error, error_rate), error)
        return gains

    def _book(self, error: np.ndarray, error_rate: np.ndarray) -> None:
        """Credit the tank with what the loop lost since the last booking beyond the port's work, with the gains in
        force: ``-(V - V_last) + F^ᵀ (e - e_last)`` (F^ constant over a physics step, so its work is exact)."""
        energy = impedance_energy(self.gains, error, error_rate)
        if self._observed is not None:
            last_energy, last_error = self._observed
            self.tank.book(last_energy - energy + float(self._port @ (error - last_error)))
        self._observed = (energy, error)

    def set_external_joint_torque(self, torque: np.ndarray | None) -> None:
        """Apply a persistent torque (n,), N·m, on the arm's joints; None clears it.

        Only ``ext_force_source="ideal"`` in joint space feeds it back (as joint-torque sensors
        would); a wrist F/T sensor cannot see it.
        """
        torque = None if torque is None else as_array("joint torque", torque, (self.n,))
        self.data.qfrc_applied[self.dof_ids] = 0.0 if torque is None else torque

    def set_external_wrench(self, wrench: np.ndarray | None) -> None:
        """Apply a persistent world-frame wrench [force (N); torque (N·m)] at the end effector; None clears it.

        It acts on the body beyond the wrist sensor, so the sensor feels it as it feels a contact. A task's
        profile (:meth:`set_external_wrench_profile`) keeps acting beside it: the two are summed.
        """
        self.user_wrench = None if wrench is None else as_array("wrench", wrench, (6,))
        self.data.xfrc_applied[self.tool_body_id] = 0.0
        self._apply_external_wrench()

    def set_external_wrench_profile(
        self, profile: Callable[[float], np.ndarray] | None, compiled: CompiledProfile | None = None
    ) -> None:
        """Apply a world-frame wrench that changes at every physics step: ``profile(t)`` (t the simulation time, s)
        gives the [force (N); torque (N·m)] (6,) the next physics step applies at the end effector, beyond the
        wrist sensor (as :meth:`set_external_wrench`); None clears it. The profile is not validated per step:
        it must return finite (6,) arrays. It is called once per physics step, after ``mj_step1``, before the law
        (it may read the arm's ``substep``, ``segment`` and the ``external_wrench`` of the last physics step). A
        wrench of :meth:`set_external_wrench` adds to it; :meth:`reset` clears both.

        ``compiled``: the same profile compiled (:class:`CompiledProfile`), which the compiled loop of
        :meth:`run_physics_steps` then runs instead, once a physics step of it has been checked against ``profile``
        bit for bit (every number and record; on a difference it is never used)."""
        self._wrench_profile = profile
        self._compiled_profile = compiled if profile is not None else None
        self.data.xfrc_applied[self.tool_body_id] = 0.0
        self._apply_external_wrench()

    def _apply_external_wrench(self) -> None:
        self._next_external_wrench()
        if self.external_wrench is not None:
            self._write_external_wrench()

    def _next_external_wrench(self) -> None:
        """``external_wrench`` for this physics step: the profile's at the data's time (it sees the last one's),
        plus the user's; None if neither is set."""
        profile, user = self._wrench_profile, self.user_wrench
        if profile is None:
            self.external_wrench = user
        else:
            compiled = self._compiled_profile
            # The compiled profile is checked once, at a physics step within a segment (at its start the target is
            # the knot itself), with the compiled law in use: at the same state, before the profile runs for real.
            check = compiled is not None and not compiled.verified and self.substep > 0 and self._compiled is not None
            expected = compiled.evaluate(self) if check else None
            wrench = profile(float(self.data.time))
            self.external_wrench = wrench if user is None else wrench + user
            if check:
                compiled.confirm(self, expected)
                if not compiled.verified:
                    self._compiled_profile = None  # another BLAS or libm: the Python profile from now on

    def _write_external_wrench(self) -> None:
        """``external_wrench`` into ``xfrc_applied`` of the tool body (the compiled step writes the same)."""
        d, body = self.data, self.tool_body_id
        force, torque = self.external_wrench[:3], self.external_wrench[3:]
        # xfrc_applied acts at the body's centre of mass: move the torque there.
        lever = d.site_xpos[self.site_id] - d.xipos[body]
        d.xfrc_applied[body, :3] = force
        d.xfrc_applied[body, 3:] = torque + cross3(lever, force)

    # -- physics step ---------------------------------------------------------------------------
    def contact_force(self) -> float:
        """Norm of the true external force on the tool (the bodies beyond the wrist sensor: contacts and any
        applied wrench), N, as MuJoCo solved it at the last physics step (``cfrc_ext``)."""
        return float(np.linalg.norm(self._tool_external_force()))

    def _tool_external_force(self) -> np.ndarray:
        """The world-frame force part of ``cfrc_ext`` summed over the tool bodies, (3,), N."""
        return self.data.cfrc_ext[self.tool_body_ids, 3:].sum(axis=0)

    def record_contact_force(self) -> None:
        """Fold the last physics step's :meth:`contact_force` into ``peak_contact_force`` (the segment's peak), and
        its contact part into :attr:`mean_contact_force`."""
        total = self._tool_external_force()
        force = float(np.linalg.norm(total))
        if force > self.peak_contact_force or force != force:  # NaN is kept: a diverged step must show
            self.peak_contact_force = force
        if self.external_wrench is not None:  # cfrc_ext counts xfrc_applied too: the mean is of contacts alone
            force = float(np.linalg.norm(total - self.external_wrench[:3]))
        self._contact_force_sum += force
        self._contact_force_count += 1

    @property
    def mean_contact_force(self) -> float:
        """Mean norm of the contact force on the tool (:meth:`contact_force` less any applied wrench) over the
        segment's physics steps recorded so far, N (0 before any)."""
        count = self._contact_force_count
        return self._contact_force_sum / count if count else 0.0

    def _cartesian_kernel(self, q, qd, terms, kinematics, elapsed) -> bool | None:
        """The compiled copy of the Cartesian law (:mod:`~impedance_gym.envs.law_kernel`): sets ``tau_cmd``
        and ``tau_applied`` and says whether it clipped; None where it defers to the reference law (a
        factorisation failed or the torque is not finite)."""
        segment, gains, posture = self.segment, self.gains, self.posture
        tau, clipped_tau = np.empty(self.n), np.empty(self.n)
        status, clipped = cartesian_torque(
            q, qd, terms.mass_matrix, terms.bias, terms.friction, kinematics.jacobian, kinematics.jacobian_dot_qd,
            kinematics.position, kinematics.rotation, segment.sample_knots, segment.start_rotation,
            segment.skew_start, segment.skew2_start, segment.duration, elapsed,
            gains.stiffness, gains.damping, gains.inertia_inv, self.wrench_feedback,
            posture.position, posture.stiffness, posture.damping, self.torque_low, self.torque_high, tau, clipped_tau,
        )  # fmt: skip
        if status != OK:
            return None
        self.tau_cmd, self.tau_applied = tau, clipped_tau
        return clipped

    def run_physics_steps(self, count: int, callback: Callable[[], None] | None = None) -> None:
        """``count`` physics steps of the lite loop (:func:`~impedance_gym.envs.robosuite_adapter.policy_step`):
        ``mj_step1``, :meth:`compute_torque` into the arm's actuators' ``ctrl``, ``mj_step2``, each.

        After a policy step's first physics step, with the compiled step in use, the loop runs in
        :meth:`_CompiledStep.run` (one compiled call per physics step, no Python around it); a physics step it
        cannot take (a failed factorisation, a non-finite torque) and the rest run here. A wrench profile runs there
        too once its compiled copy is verified (:meth:`set_external_wrench_profile`). With a profile in Python only,
        or a ``callback`` (a scene's per-physics-step work, called after the torque is written to ``ctrl``, before
        ``mj_step2``, as robosuite's ``_pre_action`` would), each physics step runs :meth:`compute_torque` here,
        which takes the compiled step all the same.
        """
        m, d = self.model, self.data
        step1, step2, ctrl, index = mujoco.mj_step1, mujoco.mj_step2, d.ctrl, self._actuator_index
        compiled = self._compiled
        profile = self._compiled_profile
        if (
            compiled is not None and compiled.verified and self.substep and self.tank is None and callback is None
            and (self._wrench_profile is None or (profile is not None and profile.verified))
        ):  # fmt: skip
            done, pending = compiled.run(self, count)
            if pending:  # mj_step1 of the next physics step has run (and the constant wrench is written)
                ctrl[index] = self._physics_step_torque()
                step2(m, d)
                done += 1
            count -= done
        if callback is None:
            for _ in range(count):
                step1(m, d)
                ctrl[index] = self.compute_torque()
                step2(m, d)
            return
        for _ in range(count):
            step1(m, d)
            ctrl[index] = self.compute_torque()
            callback()
            step2(m, d)

    def compute_torque(self) -> np.ndarray:
        """Joint torques for this physics step, clipped to the actuator range, shape (n,), N·m.

        A non-finite state or law output marks the arm ``unstable`` and returns zero torque
        instead of raising, so a diverging simulation can end its episode cleanly. The law's input
        shapes are checked at the first physics step of each policy step. In Cartesian space the
        law runs as its compiled copy (:mod:`~impedance_gym.envs.law_kernel`), which defers to the
        reference law wherever that handles a special case.
        """
        if self.external_wrench is not None:  # set (a profile or the user's): this physics step's
            self._next_external_wrench()
        return self._physics_step_torque()

    def _physics_step_torque(self) -> np.ndarray:
        """:meth:`compute_torque` once this physics step's ``external_wrench`` is known (it is written here)."""
        compiled = self._compiled
        if compiled is not None and self.substep and self.tank is None:
            tau = compiled.step(self)
            if tau is not None:
                return tau
        if self.external_wrench is not None:
            self._write_external_wrench()
        if self.substep:  # cfrc_ext holds the last physics step's forces: at substep 0, the previous segment's
            self.record_contact_force()
        q = self._qpos[self._qpos_index]
        qd = self._qvel[self._dof_index]
        elapsed = self.substep * self.dt
        self._target_at, self._target = (self.segment, elapsed), None
        check_shapes = self.substep == 0
        self.substep += 1
        try:
            terms, kinematics = self.dynamics.compute(q, qd)
            self.wrench_feedback = self.feedback.measure(kinematics.position)
            if self._cartesian:
                if check_shapes:
                    check_cartesian_shapes(
                        q, qd, kinematics, self.target, self.gains, terms, self.wrench_feedback, self.posture
                    )
                clipped = self._cartesian_kernel(q, qd, terms, kinematics, elapsed)
                if clipped is None:  # the reference law handles singular models and names non-finite inputs
                    tau = cartesian_impedance_torque(
                        q, qd, kinematics, self.target, self.gains, terms, self.wrench_feedback, self.posture,
                        check_shapes=False,
                    )  # fmt: skip
            else:
                clipped = None
                tau_ext = kinematics.jacobian.T.dot(self.wrench_feedback)
                if self.config.ext_force_source == "ideal":  # ideal joint-torque sensing sees applied torques too
                    tau_ext = tau_ext - self.data.qfrc_applied[self.dof_ids]
                tau = joint_impedance_torque(q, qd, self.target, self.gains, terms, tau_ext, check_shapes)
            if self.tank is not None:
                target = self.target
                if self._cartesian:
                    self._book(pose_error(target, kinematics), target.twist - kinematics.jacobian @ qd)
                    self._port = self.wrench_feedback
                else:
                    self._book(target.position - q, target.velocity - qd)
                    self._port = tau_ext
        except (NonFiniteError, np.linalg.LinAlgError):
            self.unstable = True
            clipped, tau = None, np.zeros(self.n)
        if clipped is None:
            self.tau_cmd = tau
            self.tau_applied = np.minimum(np.maximum(tau, self.torque_low), self.torque_high)  # np.clip, cheaper
            clipped = bool((self.tau_applied != tau).any())
        if clipped and self.tank is not None and self.tank.answers_for_debt and not self.unstable:
            # a per-joint clip can feed the designed loop (measured: the dominant unbooked path); take the nearest
            # torque in range whose difference from the command feeds it no power
            target, inertia = self.target, self.gains.inertia
            if self._cartesian:
                moment = kinematics.jacobian.T @ (inertia @ (target.twist - kinematics.jacobian @ qd))
            else:
                moment = inertia @ (target.velocity - qd)
            power = -np.linalg.solve(terms.mass_matrix, moment)  # d(dV/dt) / d(tau), since e'' moves by -J M^-1 dtau
            self.tau_applied = passive_saturation(self.tau_cmd, self.torque_low, self.torque_high, power)
        self.clipped_steps += clipped
        return self.tau_applied


class _CompiledStep:
    """The Python path of :meth:`ImpedanceArm.compute_torque` after a policy step's first physics step, as one
    compiled call (:func:`~impedance_gym.envs.law_kernel.physics_step`): Cartesian space, the exact
    ``mujoco`` model (or pinocchio's, its calls made from Python), F/T feedback without imperfections or none, any
    applied wrench (written and accounted for in the compiled step; a profile evaluated in Python before it, or its
    compiled copy in the same call), no energy tank.

    Its first step is checked against the Python path at the same state, bit for bit; on any difference (another
    numpy build's BLAS, say) it turns itself off and the Python path runs on. A step whose factorisation fails or
    whose torque is not finite also runs the Python path, which handles it.
    """

    def __init__(self, arm: ImpedanceArm, functions: np.ndarray) -> None:
        m, d = arm.model, arm.data
        feedback = arm.feedback
        site = arm.site_id
        dims = np.zeros(law_kernel.DIM_SIZE, dtype=np.int64)
        dims[: law_kernel.DIM_SITE] = (m.nq, m.nv, m.nM, m.nbody, m.nsite, m.nsensordata)
        dims[law_kernel.DIM_SITE], dims[law_kernel.DIM_SITE_BODY] = site, m.site_bodyid[site]
        dims[law_kernel.DIM_TOOL_BODY] = arm.tool_body_id
        consts = np.zeros(law_kernel.consts_size(arm.n))
        n = arm.n
        consts[:n], consts[n : 2 * n] = arm.torque_low, arm.torque_high
        consts[2 * n : 3 * n] = arm.dynamics.frictionloss
        if isinstance(feedback, ForceTorqueSensorFeedback):
            dims[law_kernel.DIM_FEEDBACK] = law_kernel.FEEDBACK_FT
            dims[law_kernel.DIM_FT_SITE], dims[law_kernel.DIM_FT_BODY] = feedback.site_id, feedback.body_id
            dims[law_kernel.DIM_FORCE_ADR] = feedback._force_adr.start
            dims[law_kernel.DIM_TORQUE_ADR] = feedback._torque_adr.start
            tool = consts[4 * n :]
            tool[:3], tool[3:12], tool[12] = (
                feedback.tool_com_local,
                feedback.tool_inertia_local.ravel(),
                feedback.tool_mass,
            )
        else:
            dims[law_kernel.DIM_FEEDBACK] = law_kernel.FEEDBACK_NONE
        consts[3 * n : 4 * n] = arm.dynamics._friction_velocity
        buffers = (d.qpos, d.qvel, d.qM, d.qfrc_bias, d.qfrc_passive, d.site_xpos, d.site_xmat, d.sensordata,
                   d.cfrc_ext, d.xmat, d.xpos, d.xipos, d.xfrc_applied)  # fmt: skip
        self._buffers = buffers  # the views stay alive with their addresses
        pointers = [m._address, d._address] + [b.ctypes.data for b in buffers]
        tools = np.asarray(arm.tool_body_ids, dtype=np.int64)
        self.layout = np.concatenate(
            (functions, pointers, dims, [n, len(tools)], arm.qpos_ids, arm.dof_ids, tools)
        ).astype(np.int64)
        self.values = np.concatenate((consts, np.zeros(law_kernel.params_size(n) + law_kernel.APPLIED_SIZE)))
        self.params = self.values[len(consts) : len(consts) + law_kernel.params_size(n)]
        self.applied = self.values[len(consts) + law_kernel.params_size(n) :]  # flag, wrench
        self.work = np.empty(m.nv * m.nv + 12 * m.nv)
        self.contact = np.zeros(3)
        self._packed: tuple = (None, None, None)
        self.verified = False
        # The pinocchio model portion runs in Python (pinocchio's own calls); the rest of the step is compiled.
        self.external_model = type(arm.dynamics) is not MujocoArmModel
        # PinocchioArm itself (not a PerturbedArmModel around it): its raw outputs go to the compiled step.
        self.pinocchio = arm.dynamics if type(arm.dynamics).__name__ == "PinocchioArm" else None
        if self.pinocchio is not None:
            self.armature_damping = np.concatenate((self.pinocchio.armature, self.pinocchio.damping))

    def _call(self, arm: ImpedanceArm, elapsed: float, out: np.ndarray) -> tuple[int, bool]:
        """The compiled step at ``elapsed`` into ``out``: (status, clipped), as :func:`law_kernel.physics_step`."""
        if not self.external_model:
            return law_kernel.physics_step(self.layout, self.values, elapsed, self.contact, self.work, out)
        q, qd = arm._qpos[arm._qpos_index], arm._qvel[arm._dof_index]
        if self.pinocchio is not None:  # pinocchio's seven calls here, its numpy steps compiled
            upper, nle, jacobian, position, rotation, accel = self.pinocchio.raw_terms(q, qd)
            return law_kernel.law_step_with_pinocchio(
                self.layout, self.values, q, qd, upper, nle, jacobian, position, rotation, accel,
                self.armature_damping, elapsed, self.contact, out,
            )  # fmt: skip
        try:
            terms, kinematics = arm.dynamics.compute(q, qd)
        except (ValueError, np.linalg.LinAlgError):  # the Python path meets (and handles) the same
            return law_kernel.FACTORISATION_FAILED, False
        return law_kernel.law_step_with_terms(
            self.layout, self.values, q, qd, terms.mass_matrix, terms.bias, terms.friction, kinematics.jacobian,
            kinematics.jacobian_dot_qd, kinematics.position, kinematics.rotation, elapsed, self.contact, out,
        )  # fmt: skip

    @classmethod
    def build(cls, arm: ImpedanceArm) -> _CompiledStep | None:
        """The compiled step for ``arm``, or None where it does not apply (the Python path then always runs)."""
        feedback = arm.feedback
        if arm.config.space != "cartesian" or type(arm.dynamics).__name__ not in ("MujocoArmModel", "PinocchioArm"):
            return None
        if not (
            isinstance(feedback, NoFeedback) or (isinstance(feedback, ForceTorqueSensorFeedback) and feedback._plain)
        ):
            return None
        functions = law_kernel.native_functions()
        return None if functions is None else cls(arm, functions)

    def _pack(self, arm: ImpedanceArm) -> None:
        segment, gains, posture = arm.segment, arm.gains, arm.posture
        p, n = self.params, arm.n
        p[0:28] = segment.sample_knots.ravel()
        p[28:37], p[37:46], p[46:55] = (
            segment.start_rotation.ravel(),
            segment.skew_start.ravel(),
            segment.skew2_start.ravel(),
        )
        p[55] = segment.duration
        p[56:92], p[92:128], p[128:164] = gains.stiffness.ravel(), gains.damping.ravel(), gains.inertia_inv.ravel()
        p[164 : 164 + n], p[164 + n : 164 + 2 * n] = posture.position, posture.stiffness
        p[164 + 2 * n : 164 + 3 * n] = posture.damping
        self._packed = (segment, gains, posture)

    def _set_applied(self, wrench: np.ndarray | None) -> None:
        applied = self.applied
        if wrench is None:
            applied[0] = 0.0
        else:
            applied[0], applied[1:] = 1.0, wrench

    def step(self, arm: ImpedanceArm) -> np.ndarray | None:
        """One physics step (substep > 0) once its ``external_wrench`` is known; None if the Python path must run
        it (nothing changed then but the applied wrench, which the Python path writes again, the same)."""
        self.ensure_packed(arm)
        if not self.verified:
            return self._verify(arm)
        self._set_applied(arm.external_wrench)
        n = arm.n
        contact = self.contact
        contact[0], contact[1], contact[2] = arm.peak_contact_force, arm._contact_force_sum, arm._contact_force_count
        out = np.empty(2 * n + 6)
        elapsed = arm.substep * arm.dt
        status, clipped = self._call(arm, elapsed, out)
        if status != OK:
            return None
        arm.peak_contact_force, arm._contact_force_sum = float(contact[0]), float(contact[1])
        arm._contact_force_count = int(contact[2])
        arm._target_at, arm._target = (arm.segment, elapsed), None
        arm.substep += 1
        arm.tau_cmd, arm.tau_applied, arm.wrench_feedback = out[:n], out[n : 2 * n], out[2 * n :]
        arm.clipped_steps += clipped
        return arm.tau_applied

    def run(self, arm: ImpedanceArm, count: int) -> tuple[int, bool]:
        """Up to ``count`` physics steps (``mj_step1``, the compiled step into the arm's ``ctrl``, ``mj_step2``),
        the arm's state brought up to date at the end; a wrench profile only through its verified compiled copy
        (:class:`CompiledProfile`), in the same call. Returns ``(done, pending)``: the physics steps taken,
        and whether ``mj_step1`` of one more has run whose torque the Python path must compute (its compiled step
        failed: nothing of it was kept but the applied wrench and the profile's records of that step, which the
        Python path then takes as this step's, without calling the profile again)."""
        self.ensure_packed(arm)
        m, d, n = arm.model, arm.data, arm.n
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        layout, values, work, contact = self.layout, self.values, self.work, self.contact
        self._set_applied(arm.external_wrench)  # the user's (constant), or the profile's at the last physics step
        if self.external_model:
            call = self._call

            def physics_step(layout, values, elapsed, contact, work, out):
                return call(arm, elapsed, out)
        else:
            physics_step = law_kernel.physics_step
        profile = arm._compiled_profile if arm._wrench_profile is not None else None
        if profile is not None:
            extra, evaluate, fused = profile.begin(arm, count), profile.evaluate_kernel, profile.kernel
            if self.external_model:
                fused = None
        contact[0], contact[1], contact[2] = arm.peak_contact_force, arm._contact_force_sum, arm._contact_force_count
        out = np.empty(2 * n + 6)
        ctrl, index, torque = d.ctrl, arm._actuator_index, out[n : 2 * n]
        substep, dt, clipped_steps, done, pending = arm.substep, arm.dt, 0, 0, False
        for _ in range(count):
            step1(m, d)
            if profile is None:
                status, clipped = physics_step(layout, values, substep * dt, contact, work, out)
            elif fused is not None:
                status, clipped = fused(layout, values, *extra, d.time, substep * dt, contact, work, out)
            else:
                evaluate(layout, values, *extra, d.time, substep * dt)
                status, clipped = physics_step(layout, values, substep * dt, contact, work, out)
            if status != OK:
                pending = True
                break
            ctrl[index] = torque
            clipped_steps += clipped
            substep += 1
            step2(m, d)
            done += 1
        if done:
            arm.peak_contact_force, arm._contact_force_sum = float(contact[0]), float(contact[1])
            arm._contact_force_count = int(contact[2])
            arm._target_at, arm._target = (arm.segment, (substep - 1) * dt), None
            arm.substep = substep
            arm.clipped_steps += clipped_steps
            arm.tau_cmd, arm.tau_applied, arm.wrench_feedback = out[:n], out[n : 2 * n], out[2 * n :]
        if profile is not None:  # the profile's records and state, and the wrench of the last step evaluated
            profile.end(arm)
            arm.external_wrench = self.applied[1:].copy()
        return done, pending

    def ensure_packed(self, arm: ImpedanceArm) -> None:
        """``params`` up to date with the arm's segment, gains and posture."""
        packed = self._packed
        if packed[0] is not arm.segment or packed[1] is not arm.gains or packed[2] is not arm.posture:
            self._pack(arm)

    _STATE = ("substep", "peak_contact_force", "_contact_force_sum", "_contact_force_count", "clipped_steps",
              "_target_at", "_target", "tau_cmd", "tau_applied", "wrench_feedback", "unstable")  # fmt: skip
    _RESULT = ("tau_cmd", "tau_applied", "wrench_feedback", "peak_contact_force", "_contact_force_sum", "clipped_steps")

    def _verify(self, arm: ImpedanceArm) -> np.ndarray | None:
        """Run the compiled step and the Python path at this state; keep the compiled one if they agree bit for
        bit. Returns None (the caller runs the Python path, for real, after this)."""
        saved = [getattr(arm, name) for name in self._STATE]
        self.verified = True
        if self.step(arm) is None:  # a case the Python path handles: try again at the next step
            self.verified = False
            return None
        mine = [np.copy(getattr(arm, name)) for name in self._RESULT]
        xfrc = arm.data.xfrc_applied[arm.tool_body_id]
        mine_xfrc = xfrc.copy()  # what the compiled step wrote (an applied wrench), or what was there
        for name, value in zip(self._STATE, saved, strict=True):
            setattr(arm, name, value)
        compiled, arm._compiled = arm._compiled, None
        try:
            arm._physics_step_torque()  # this physics step's wrench is known: the profile is not called again
        finally:
            arm._compiled = compiled
        same = all(np.array_equal(a, getattr(arm, b)) for a, b in zip(mine, self._RESULT, strict=True))
        same = same and np.array_equal(mine_xfrc, xfrc)
        for name, value in zip(self._STATE, saved, strict=True):
            setattr(arm, name, value)
        if not same:
            arm._compiled = None  # another BLAS or libm: the Python path from now on
        return None


class CompiledProfile(Protocol):
    """A wrench profile compiled (:meth:`ImpedanceArm.set_external_wrench_profile`'s ``compiled``): e.g.
    :class:`~impedance_gym.envs.polish_v0.CompiledSpindle`.

    ``kernel(layout, values, *extra, time, elapsed, contact, work, out)`` evaluates the profile (the user's wrench
    added) into the applied-wrench block of ``values`` and runs :func:`~impedance_gym.envs.law_kernel.physics_step`;
    ``evaluate_kernel(layout, values, *extra, time, elapsed)`` evaluates it alone (``layout``, ``values`` those of
    :class:`_CompiledStep`; ``time`` the simulation time and ``elapsed`` the time into the segment, s).
    """

    verified: bool
    kernel: Callable[..., tuple[int, bool]]
    evaluate_kernel: Callable[..., None]

    def begin(self, arm: ImpedanceArm, count: int) -> tuple:
        """Load the profile's state before up to ``count`` physics steps; returns the kernels' ``extra``."""

    def end(self, arm: ImpedanceArm) -> None:
        """Hand the state and the records of the physics steps run since :meth:`begin` back to the profile's owner."""

    def evaluate(self, arm: ImpedanceArm) -> object:
        """The compiled evaluation at the arm's state (after ``mj_step1``), kept aside: no effect on the owner."""

    def confirm(self, arm: ImpedanceArm, expected: object) -> None:
        """After the Python profile ran at the same state: ``verified`` if it gave exactly ``expected``."""


def _as_slice(ids: np.ndarray) -> slice | np.ndarray:
    """``ids`` as a slice when they are consecutive (a view, cheaper than an index array), else ``ids``."""
    if len(ids) and (np.diff(ids) == 1).all():
        return slice(int(ids[0]), int(ids[-1]) + 1)
    return ids
