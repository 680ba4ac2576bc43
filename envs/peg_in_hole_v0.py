"""PegInHole-v0: single-arm insertion of a square peg into a tight square hole, Cartesian or joint impedance.

## Description
A 20 mm square, 80 mm long peg is mounted rigidly on the arm's flange, below
the wrist force-torque sensor (robosuite's null gripper: no fingers, so the
peg is part of the sensed tool, and its mass is compensated like a gripper's).
The end-effector point, where the impedance acts and where ``info["ee_pos"]``
is, is the centre of the peg's tip face: rotational stiffness acts about the
tip (a remote centre of compliance).

A fixture stands on the table: a 10 cm square block, 15 cm tall, with a square
hole in its top, 40 mm deep (to its floor), whose upper edge carries a 45°
chamfer (4 mm by default). The hole is ``peg width + clearance`` wide, so
``clearance`` is the *total* play across the hole: 1 mm by default, 0.5 mm per
side when the peg is centred.

Each episode starts with the peg vertical, its tip 5 cm above the hole's top
(robosuite's initial joint configuration, corrected once by inverse kinematics
so the peg is vertical and its tip at that height). At every reset the fixture
is moved, with ``self.np_random``, by up to ``hole_randomisation`` in x and y
(uniform) and ``hole_yaw_randomisation`` in yaw from the spot right below the
tip. The policy sees the hole's pose through a noisy estimate, drawn once
per episode (a perception error, not white noise it could average away):
Gaussian, ``hole_position_noise`` standard deviation on x and y and
``hole_yaw_noise`` on yaw; the height is exact. With 2 mm of noise against
0.5 mm of play per side, aiming is not enough: the chamfer and a compliant
arm have to finish the alignment.

What the gains do (Panda, :class:`ScriptedInsertion`, fixed gains, seeds 0-19):
stiff gains (5000 N/m, 300 N·m/rad) insert in 95 % of episodes but push
through the chamfer with 58 N of step-mean force (median of each episode's
worst step; up to 380 N when jammed); stiff sideways with a soft 600 N/m push
insert in 40 %; sideways-compliant gains (150 N/m) insert in 95 % at 27 N.

## Action space
``Box(-1, 1)``, laid out as ``[trajectory | stiffness | damping ratio | inertia]``
(the gains slices the mode has; see :mod:`impedance_gym.envs.action_space`).
Cartesian: trajectory is (dx, dy, dz, drx, dry, drz), at most 1 cm and
0.05 rad per step; the virtual target stays, per axis, within
``max_spring_wrench / K*`` of the measured pose, so the spring commands at
most 40 N and 4 N·m per axis by default whatever K* (until issue 10 this was a
3 cm and 0.2 rad offset bound, i.e. ``K* x 3 cm``; the scripted figures above
were measured with it). Joint: one increment of at most 0.05 rad per joint.

## Observation space
float32 vector: the base's (end-effector position, orientation, velocities,
F/T wrench scaled by (20 N, 2 N·m), virtual-target offset, joint state in joint
space, normalised gains; see :class:`~impedance_gym.envs.robosuite_env.RobosuiteImpedanceEnv`),
then the task's 8 entries:

=====  ==========================================================================
index  task entry
=====  ==========================================================================
0-2    observed hole-top centre minus peg tip, world frame, in cm (x, y noisy; z exact)
3      insertion depth: tip depth below the hole's top / hole depth (negative above)
4-5    peg tilt: the peg axis' x and y components (0 when vertical)
6      yaw of the peg relative to the observed hole yaw, rad, wrapped to [-pi/4, pi/4)
7      episode time fraction
=====  ==========================================================================

## Rewards
Per step, with ``lateral`` the distance of the tip from the true hole axis,
``depth`` the tip's depth below the hole's top, and ``F`` the magnitude of the
true contact force on the peg averaged over the step's physics steps (the
peak over the physics steps of the true external force on the tool, peg
included, is ``info["peak_contact_force"]``; impacts of the arm's 20 to 50 kg of
reflected inertia give peaks of hundreds of newtons for a millisecond):

* ``approach``: ``-0.5 * lateral / (lateral + 1 cm)``: -0.25 at 1 cm, with a
  gradient at any distance (random early actions carry the peg many cm away).
* ``descent``: ``0.5 * (1 - min(lateral / 1 cm, 1)) * clip(1 - height / 5 cm, 0, 1)``,
  with ``height`` the tip's height above the hole's top (0 below it): lowering
  the peg pays only as far as it is over the hole.
* ``insertion``: ``clip(depth / 3 cm, 0, 1)`` while the tip is inside the hole's
  opening (else 0).
* ``success``: ``+1`` while :meth:`is_success` holds.
* ``excess_force``: ``-min(max(0, F - 40 N) / 40 N, 2)``: bounded, so that one
  jam does not outweigh an episode of progress (an unbounded penalty made the
  early, random-action returns mostly force noise). 40 N is the env attribute
  ``force_limit``.

The reward is their sum, exactly; each is in ``info["reward/<name>"]``. A
stable step earns at least -2.5 (:meth:`PegInHoleEnv.worst_step_reward`); a
step on which the simulation diverges earns -2.5 for itself and for every
step it cuts off (``info["reward/diverged"]``).

## Episode end
Truncated after 100 steps (5 s at 20 Hz) by the registration's time limit;
terminated only if the simulation diverges (``info["sim_unstable"]``).
Success is ``info["is_success"]`` at the episode's last step: the tip is then
inside the hole's opening and at least 3 cm (of 4) below its top (False on a
diverged step). The episode goes on after the peg first gets in: holding it
in keeps earning ``success``, pulling it out loses the episode's success.
The time-fraction observation divides by the time limit's ``max_episode_steps``.

## Arguments
Those of :class:`~impedance_gym.envs.robosuite_env.RobosuiteImpedanceEnv` (``robot``,
default ``"Panda"``; any robosuite single arm: Sawyer, IIWA, UR5e, Kinova3 ...), plus:

* ``clearance`` (m, default 0.001): hole width minus peg width, in (0, 0.01].
* ``chamfer`` (m, default 0.004): width (and height) of the 45° chamfer on the
  hole's edge, in [0, 0.01]; 0 gives a sharp edge.
* ``hole_position_noise`` (m, default 0.002): standard deviation of the observed
  hole position's error, x and y.
* ``hole_randomisation`` (m, default 0.005): the hole moves uniformly within
  ``± hole_randomisation`` in x and y of the point below the start tip.
* ``hole_yaw_randomisation`` (rad, default 0.0): uniform yaw range of the hole
  about the peg's start yaw.
* ``hole_yaw_noise`` (rad, default 0.0): standard deviation of the observed yaw's
  error (drawn once per episode). A square peg enters a hole 1 mm wider only
  within about ±2.9° of the hole's yaw.

``gain_bounds["M"]`` are multiples of the arm's own inertia per axis (default
0.75 to 4, above the 0.6 inertia floor: the inertia action acts in contact);
``fixed_gains["M"]`` is in kg and kg·m². ``max_spring_wrench`` defaults to
(40 N, 4 N·m) per axis.

:class:`ScriptedInsertion` is a reference policy (align over the observed hole,
then descend under impedance).

## Version history
* v0: initial release. Revised in place (nothing depended on it yet, issue 10):
  the virtual target's fixed offset bound became the spring-wrench bound
  ``max_spring_wrench``; fluid drag off; M* action relative to the arm's
  inertia (``gain_bounds["M"]`` are ratios); ``peak_contact_force`` and the
  ``force_limit`` attribute; the episode length read from the time limit; a
  divergence penalty; only real simulation failures are ``sim_unstable``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from typing import Any

import mujoco
import numpy as np
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.arenas import TableArena
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.mjcf_utils import array_to_string, find_elements

from ..control import so3_log
from .robosuite_env import RobosuiteImpedanceEnv

EPISODE_STEPS = 100
PEG_WIDTH = 0.02  # m, square section
PEG_LENGTH = 0.08  # m, flange to tip
PEG_MASS = 0.1  # kg
HOLE_DEPTH = 0.04  # m, top surface to the hole's floor
SUCCESS_DEPTH = 0.03  # m
FIXTURE_HALF_WIDTH = 0.05  # m
FIXTURE_HEIGHT = 0.15  # m above the table top
START_HEIGHT = 0.05  # m, tip above the hole's top at reset
TABLE_TOP = 0.8  # m
FORCE_LIMIT = 40.0  # N
FORCE_SCALE = 40.0  # N of excess per unit of penalty
FORCE_PENALTY_CAP = 2.0  # the most the force term takes per step
TASK_OBS_DIM = 8
POSITION_SCALE = 0.01  # m per observation unit

# Peg and fixture contacts: friction 0.4; constraint time constant 10 ms (5 physics steps) and impedance 0.95-0.99,
# stiffer than MuJoCo's default (20 ms, 0.9-0.95): 30 N pushes the peg < 0.1 mm into a wall (tested).
CONTACT = {"friction": "0.4 0.005 0.0001", "solref": "0.01 1", "solimp": "0.95 0.99 0.001 0.5 2", "condim": "3"}
# Collision bits: the peg (bit 2) touches only the fixture and the table (bits 1 and 2), never the arm (bit 1).
PEG_BITS = {"contype": "2", "conaffinity": "2"}
FIXTURE_BITS = {"contype": "3", "conaffinity": "3"}


def _quat_from_matrix(rotation: np.ndarray) -> np.ndarray:
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.asarray(rotation, dtype=float).reshape(9))
    return quat


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _wrap_quarter(angle: float) -> float:
    """``angle`` wrapped to [-pi/4, pi/4): a square looks the same every quarter turn."""
    return float((angle + math.pi / 4) % (math.pi / 2) - math.pi / 4)


def fixture_boxes(hole_width: float, chamfer: float) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """The fixture's boxes in its frame (origin on the table, below the hole's axis; z up).

    Returns:
        ``(name, centre (3,), half sizes (3,), rotation (3, 3))`` per box: a pedestal up to
        the hole's floor, four walls, and, with a chamfer, four upper walls set back by the
        chamfer and four boxes tilted 45° whose faces are the chamfer.
    """
    a, c, big = hole_width / 2, chamfer, FIXTURE_HALF_WIDTH
    floor, top = FIXTURE_HEIGHT - HOLE_DEPTH, FIXTURE_HEIGHT
    eye = np.eye(3)
    boxes = [("pedestal", np.array([0.0, 0.0, floor / 2]), np.array([big, big, floor / 2]), eye)]

    def ring(name: str, inner: float, low: float, high: float) -> None:
        """Four walls around the square opening of half width ``inner``, from z=low to z=high."""
        half_z, mid_z = (high - low) / 2, (high + low) / 2
        half_t = (big - inner) / 2
        boxes.append((f"{name}_px", np.array([inner + half_t, 0.0, mid_z]), np.array([half_t, big, half_z]), eye))
        boxes.append((f"{name}_nx", np.array([-inner - half_t, 0.0, mid_z]), np.array([half_t, big, half_z]), eye))
        boxes.append((f"{name}_py", np.array([0.0, inner + half_t, mid_z]), np.array([inner, half_t, half_z]), eye))
        boxes.append((f"{name}_ny", np.array([0.0, -inner - half_t, mid_z]), np.array([inner, half_t, half_z]), eye))

    if c == 0:
        ring("wall", a, floor, top)
        return boxes
    ring("wall", a, floor, top - c)
    ring("rim", a + c, top - c, top)
    # +x chamfer: its top face is the plane through (a, top - c) and (a + c, top), tilted 45° about y.
    t = c / 2
    slope = _rot_y(-math.pi / 4)  # local x along the slope, local z along its outward normal (-1, 0, 1)/sqrt2
    centre = np.array([a + c / 2 + t / math.sqrt(2), 0.0, top - c / 2 - t / math.sqrt(2)])
    half = np.array([c / math.sqrt(2), a + c, t])  # half the slope's length, the side's length, thickness
    for k, name in enumerate(("px", "py", "nx", "ny")):
        turn = _rot_z(k * math.pi / 2)
        boxes.append((f"chamfer_{name}", turn @ centre, half.copy(), turn @ slope))
    return boxes


class ImpedancePegInHoleScene(ManipulationEnv):
    """robosuite scene for PegInHole: a peg on the flange, a fixture with a chamfered square hole on a table.

    Registered with robosuite by subclassing. The arm has no gripper (robosuite's null
    gripper, which carries the F/T sensor); the peg is a child body of its ``eef`` body,
    and the gripper's ``grip_site`` is moved to the peg's tip.

    Args:
        robots: robosuite robot name.
        clearance: hole width minus peg width, m.
        chamfer: chamfer width, m.
        kwargs: passed to :class:`ManipulationEnv` (``gripper_types`` is forced to None).
    """

    def __init__(self, robots, clearance: float = 0.001, chamfer: float = 0.004, reward_shaping: bool = True,
                 **kwargs: Any) -> None:  # fmt: skip
        self.table_full_size = (0.8, 0.8, 0.05)
        self.table_offset = np.array((0.0, 0.0, TABLE_TOP))
        self.clearance = float(clearance)
        self.chamfer = float(chamfer)
        self.hole_width = PEG_WIDTH + self.clearance
        self.force_limit = FORCE_LIMIT
        self.start_qpos: np.ndarray | None = None
        kwargs["gripper_types"] = None
        kwargs.setdefault("initialization_noise", None)
        super().__init__(robots=robots, **kwargs)

    # -- model -------------------------------------------------------------------------------------
    def _load_model(self) -> None:
        super()._load_model()
        robot = self.robots[0]
        robot.robot_model.set_base_xpos(robot.robot_model.base_xpos_offset["table"](self.table_full_size[0]))
        arena = TableArena(table_full_size=self.table_full_size, table_offset=self.table_offset)
        arena.set_origin([0, 0, 0])
        table = find_elements(arena.worldbody, tags="geom", attribs={"name": "table_collision"}, return_first=True)
        table.attrib.update(FIXTURE_BITS)  # the peg must not pass through the table either
        self._attach_peg(robot.gripper["right"])
        self.model = ManipulationTask(mujoco_arena=arena, mujoco_robots=[r.robot_model for r in self.robots])
        self.model.worldbody.append(self._fixture_xml())

    def _attach_peg(self, gripper) -> None:
        # robosuite has merged the gripper into the robot model: edit it there, before the task is assembled.
        eef = find_elements(self.robots[0].robot_model.worldbody, tags="body",
                            attribs={"name": gripper.naming_prefix + "eef"}, return_first=True)  # fmt: skip
        peg = ET.SubElement(eef, "body", name="peg", pos="0 0 0")
        half = array_to_string([PEG_WIDTH / 2, PEG_WIDTH / 2, PEG_LENGTH / 2])
        centre = array_to_string([0, 0, PEG_LENGTH / 2])
        ET.SubElement(peg, "geom", name="peg_collision", type="box", size=half, pos=centre, mass=str(PEG_MASS),
                      group="0", rgba="0.8 0.5 0.2 1", **CONTACT, **PEG_BITS)  # fmt: skip
        ET.SubElement(peg, "geom", name="peg_visual", type="box", size=half, pos=centre, mass="0", group="1",
                      contype="0", conaffinity="0", rgba="0.8 0.5 0.2 1")  # fmt: skip
        site_name = gripper.important_sites["grip_site"]
        site = find_elements(eef, tags="site", attribs={"name": site_name}, return_first=True)
        site.set("pos", array_to_string([0, 0, PEG_LENGTH]))  # the end-effector point is the peg's tip

    def _fixture_xml(self) -> ET.Element:
        body = ET.Element("body", name="fixture", pos=array_to_string([0, 0, TABLE_TOP]))
        for name, centre, half, rotation in fixture_boxes(self.hole_width, self.chamfer):
            common = {"type": "box", "pos": array_to_string(centre), "size": array_to_string(half),
                      "quat": array_to_string(_quat_from_matrix(rotation))}  # fmt: skip
            ET.SubElement(body, "geom", name=f"fixture_{name}", group="0", rgba="0.5 0.5 0.55 1",
                          **common, **CONTACT, **FIXTURE_BITS)  # fmt: skip
            ET.SubElement(body, "geom", name=f"fixture_{name}_visual", group="1", contype="0", conaffinity="0",
                          rgba="0.45 0.5 0.6 1", **common)  # fmt: skip
        return body

    def _setup_references(self) -> None:
        super()._setup_references()
        m = self.sim.model._model
        self.fixture_body_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "fixture")
        self.peg_body_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "peg")
        self.peg_geom_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "peg_collision")
        self.grip_site_id = mujoco.mj_name2id(
            m, mujoco.mjtObj.mjOBJ_SITE, self.robots[0].gripper["right"].important_sites["grip_site"]
        )

    # -- start pose ----------------------------------------------------------------------------------
    def _reset_internal(self) -> None:
        super()._reset_internal()
        robot = self.robots[0]
        if self.start_qpos is None:
            self.start_qpos = self._solve_start_pose()
            robot.init_qpos = self.start_qpos.copy()
        self.sim.data.qpos[robot._ref_joint_pos_indexes] = self.start_qpos
        self.sim.data.qvel[robot._ref_joint_vel_indexes] = 0.0
        self.sim.forward()

    def _solve_start_pose(self) -> np.ndarray:
        """Joint angles near robosuite's initial ones with the peg vertical and its tip START_HEIGHT above the hole.

        Damped least squares on the tip site's pose; the target keeps the tip's x, y and the peg's yaw.
        """
        robot = self.robots[0]
        m = self.sim.model._model
        d = mujoco.MjData(m)
        d.qpos[:] = self.sim.data._data.qpos
        qpos_ids = np.asarray(robot._ref_joint_pos_indexes)
        dof_ids = np.asarray(robot._ref_joint_vel_indexes)
        site = self.grip_site_id
        mujoco.mj_kinematics(m, d)
        start = d.site_xpos[site].copy()
        heading = d.site_xmat[site].reshape(3, 3)[:, 0].copy()
        heading[2] = 0.0
        heading /= np.linalg.norm(heading)
        down = np.array([0.0, 0.0, -1.0])
        goal_rotation = np.column_stack((heading, np.cross(down, heading), down))
        goal_position = np.array([start[0], start[1], TABLE_TOP + FIXTURE_HEIGHT + START_HEIGHT])
        low, high = m.jnt_range[robot._ref_joint_indexes].T
        limited = m.jnt_limited[robot._ref_joint_indexes].astype(bool)
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        for _ in range(200):
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            error = np.concatenate((goal_position - d.site_xpos[site],
                                    so3_log(goal_rotation @ d.site_xmat[site].reshape(3, 3).T)))  # fmt: skip
            if np.linalg.norm(error) < 1e-9:
                break
            mujoco.mj_jacSite(m, d, jacp, jacr, site)
            jac = np.vstack((jacp, jacr))[:, dof_ids]
            step = jac.T @ np.linalg.solve(jac @ jac.T + 1e-6 * np.eye(6), error)
            q = d.qpos[qpos_ids] + step
            d.qpos[qpos_ids] = np.where(limited, np.clip(q, low, high), q)
        else:
            raise RuntimeError(f"no start pose with a vertical peg for {type(robot.robot_model).__name__}")
        return d.qpos[qpos_ids].copy()

    # -- contact force statistics over each policy step -------------------------------------------------
    def _pre_action(self, action, policy_step: bool = False) -> None:
        # Called at every physics step, after mj_step1: cfrc_ext holds the previous physics step's contact
        # forces (the peg carries no applied force, so its external force is all contact).
        force = float(np.linalg.norm(self.sim.data._data.cfrc_ext[self.peg_body_id, 3:]))
        if policy_step:
            self.force_sum, self.force_peak, self.force_count = 0.0, 0.0, 0
        self.force_sum += force
        self.force_peak = max(self.force_peak, force)
        self.force_count += 1
        super()._pre_action(action, policy_step)

    def step_contact_force(self) -> tuple[float, float]:
        """Mean and peak magnitude of the peg's contact force over the last policy step's physics steps, N."""
        count = getattr(self, "force_count", 0)
        return (self.force_sum / count, self.force_peak) if count else (0.0, 0.0)

    def reward(self, action=None) -> float:
        return 0.0

    def _check_success(self) -> bool:
        return False


class PegInHoleEnv(RobosuiteImpedanceEnv):
    """Insert a square peg into a tight square hole; see the module docstring."""

    robosuite_task = "ImpedancePegInHoleScene"
    trajectory_scale = (0.01, 0.05)
    default_episode_steps = EPISODE_STEPS
    gripper_action = 0.0

    def _configure_task(
        self,
        clearance: float = 0.001,
        chamfer: float = 0.004,
        hole_position_noise: float = 0.002,
        hole_randomisation: float = 0.005,
        hole_yaw_randomisation: float = 0.0,
        hole_yaw_noise: float = 0.0,
    ) -> None:
        checks = {
            "clearance": (clearance, 0.0, 0.01, False),
            "chamfer": (chamfer, 0.0, 0.01, True),
            "hole_position_noise": (hole_position_noise, 0.0, 0.02, True),
            "hole_randomisation": (hole_randomisation, 0.0, 0.03, True),
            "hole_yaw_randomisation": (hole_yaw_randomisation, 0.0, math.pi / 4, True),
            "hole_yaw_noise": (hole_yaw_noise, 0.0, 0.2, True),
        }
        for name, (value, low, high, closed) in checks.items():
            value = float(value)
            if not (np.isfinite(value) and (low <= value if closed else low < value) and value <= high):
                bracket = "[" if closed else "("
                raise ValueError(f"{name} must be in {bracket}{low}, {high}], got {value!r}")
        self.clearance = float(clearance)
        self.chamfer = float(chamfer)
        self.hole_position_noise = float(hole_position_noise)
        self.hole_randomisation = float(hole_randomisation)
        self.hole_yaw_randomisation = float(hole_yaw_randomisation)
        self.hole_yaw_noise = float(hole_yaw_noise)
        self.hole_width = PEG_WIDTH + self.clearance
        self.force_limit = FORCE_LIMIT
        self.robosuite_kwargs = {"clearance": self.clearance, "chamfer": self.chamfer}

    # -- geometry ------------------------------------------------------------------------------------
    @property
    def peg_body_id(self) -> int:
        return self.sim_env.peg_body_id

    @property
    def fixture_body_id(self) -> int:
        return self.sim_env.fixture_body_id

    def place_hole(self, x: float, y: float, yaw: float) -> None:
        """Move the fixture so the hole's axis passes through (x, y) (world, m), turned by ``yaw`` (rad)."""
        self.hole_yaw = float(yaw)
        self.hole_top = np.array([x, y, TABLE_TOP + FIXTURE_HEIGHT])
        self.hole_rotation = _rot_z(self.hole_yaw)
        self.model.body_pos[self.fixture_body_id] = (x, y, TABLE_TOP)
        self.model.body_quat[self.fixture_body_id] = _quat_from_matrix(self.hole_rotation)
        mujoco.mj_kinematics(self.model, self.data)

    def _reset_task(self) -> None:
        rng = self.np_random
        tip, rotation = self._ee_pose()
        self.start_yaw = math.atan2(rotation[1, 0], rotation[0, 0])
        shift = rng.uniform(-1.0, 1.0, 2) * self.hole_randomisation
        yaw = self.start_yaw + rng.uniform(-1.0, 1.0) * self.hole_yaw_randomisation
        self.place_hole(tip[0] + shift[0], tip[1] + shift[1], yaw)
        self.hole_estimate = self.hole_top + np.r_[rng.normal(0.0, 1.0, 2) * self.hole_position_noise, 0.0]
        self.hole_yaw_estimate = self.hole_yaw + rng.normal() * self.hole_yaw_noise

    def tip_in_hole_frame(self) -> np.ndarray:
        """The peg tip relative to the centre of the hole's top, in the hole's frame (3,), m."""
        return self.hole_rotation.T @ (self._ee_pose()[0] - self.hole_top)

    def _peg_yaw(self) -> float:
        rotation = self._ee_pose()[1]
        return math.atan2(rotation[1, 0], rotation[0, 0])

    def _geometry(self) -> dict[str, float]:
        local = self.tip_in_hole_frame()
        return {
            "lateral": float(np.hypot(local[0], local[1])),
            "depth": float(-local[2]),
            "inside": bool(max(abs(local[0]), abs(local[1])) < self.hole_width / 2),
            "yaw": _wrap_quarter(self._peg_yaw() - self.hole_yaw),
        }

    def _contact_force(self) -> tuple[float, float]:
        """Mean and peak contact force on the peg over the last step, N (zero right after a reset)."""
        return self.sim_env.step_contact_force() if self.elapsed_steps else (0.0, 0.0)

    # -- task hooks ----------------------------------------------------------------------------------
    def _task_observation(self) -> np.ndarray:
        tip, rotation = self._ee_pose()
        g = self._geometry()
        axis = rotation[:, 2]
        return np.concatenate((
            (self.hole_estimate - tip) / POSITION_SCALE,
            [g["depth"] / HOLE_DEPTH],
            axis[:2],
            [_wrap_quarter(self._peg_yaw() - self.hole_yaw_estimate), self.elapsed_steps / self.episode_steps],
        ))  # fmt: skip

    def _reward_terms(self) -> dict[str, float]:
        g = self._geometry()
        force = self._contact_force()[0]
        misalignment = min(g["lateral"] / 0.01, 1.0)
        height = max(0.0, -g["depth"])
        return {
            "approach": -0.5 * g["lateral"] / (g["lateral"] + 0.01),
            "descent": 0.5 * (1.0 - misalignment) * float(np.clip(1.0 - height / START_HEIGHT, 0.0, 1.0)),
            "insertion": float(np.clip(g["depth"] / SUCCESS_DEPTH, 0.0, 1.0)) if g["inside"] else 0.0,
            "success": 1.0 if self._is_success() else 0.0,
            "excess_force": -min(max(0.0, force - self.force_limit) / FORCE_SCALE, FORCE_PENALTY_CAP),
        }

    def worst_step_reward(self) -> float:
        """-2.5: ``approach`` at its -0.5 limit and ``excess_force`` at its cap (the other terms are >= 0)."""
        return -0.5 - FORCE_PENALTY_CAP

    def _is_success(self) -> bool:
        g = self._geometry()
        return g["inside"] and g["depth"] >= SUCCESS_DEPTH

    def _task_info(self) -> dict[str, Any]:
        g = self._geometry()
        return {
            "insertion_depth": g["depth"],
            "lateral_error": g["lateral"],
            "contact_force": self._contact_force()[0],
            "hole_position": self.hole_top.copy(),
        }


class ScriptedInsertion:
    """Reference policy for Cartesian PegInHole: align over the *observed* hole, then descend.

    It reads only the observation (the noisy hole estimate, the peg's tilt and yaw,
    the virtual-target offset) and works in every gains mode, holding any gain
    slices at ``gain_action`` (unit coordinates).

    1. Align: the virtual target goes over the observed hole at the start height,
       upright and turned to the observed yaw, plus an integral term on the tip's
       remaining error (low stiffness leaves the arm short of its target: joint
       friction). The phase ends once the tip is within ``align_tolerance`` of the
       observed axis, or after ``align_steps`` steps.
    2. Descend: the lateral target is frozen and the target is lowered towards
       3.5 cm below the hole's top, ``descent_rate`` per step, slowing to
       ``contact_rate`` within ``slow_zone`` of the top. The impedance and the
       chamfer do the rest; there is no search.

    Args:
        env: the (possibly wrapped) PegInHole env, Cartesian space.
        descent_rate, contact_rate: m per step.
        slow_zone: m above the hole's top.
        align_tolerance: m.
        align_steps: the most steps spent aligning.
        gain_action: value of every gain slice of the action, in [-1, 1].
    """

    def __init__(self, env, descent_rate: float = 0.005, contact_rate: float = 0.002, slow_zone: float = 0.01,
                 align_tolerance: float = 0.001, align_steps: int = 30, gain_action: float = 0.0) -> None:  # fmt: skip
        base = env.unwrapped
        if base.space_name != "cartesian":
            raise ValueError("ScriptedInsertion needs space='cartesian'")
        self.scale_p, self.scale_r = base.trajectory_scale
        self.action_dim = base.action_space.shape[0]
        self.descent_rate, self.contact_rate, self.slow_zone = descent_rate, contact_rate, slow_zone
        self.align_tolerance, self.align_steps, self.gain_action = align_tolerance, align_steps, gain_action
        self.reset()

    def reset(self) -> None:
        """Start a new episode (phase 1)."""
        self.descending = False
        self.steps = 0
        self.bias = np.zeros(2)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        task = np.asarray(obs[-TASK_OBS_DIM:], dtype=float)
        to_hole = task[:3] * POSITION_SCALE  # observed hole top minus tip, m
        axis_x, axis_y, yaw_error = task[4], task[5], task[6]
        offset = np.asarray(obs[21:27], dtype=float)  # virtual target minus measured pose (position, rotation)
        self.steps += 1
        if not self.descending:
            if np.hypot(*to_hole[:2]) < self.align_tolerance or self.steps > self.align_steps:
                self.descending = True
            else:
                self.bias += 0.3 * to_hole[:2]
        move = np.zeros(3)
        if self.descending:
            goal_z = to_hole[2] - (SUCCESS_DEPTH + 0.005)  # relative to the tip
            rate = self.contact_rate if -to_hole[2] < self.slow_zone else self.descent_rate
            move[2] = max(-rate, goal_z - offset[2])
        else:
            move[:2] = to_hole[:2] + self.bias - offset[:2]
            move[2] = -offset[2]
        # Rotation (world frame) that makes the peg vertical and turns it to the observed yaw, minus the target's.
        turn = np.array([-axis_y, axis_x, -yaw_error]) - offset[3:]
        action = np.full(self.action_dim, self.gain_action)
        action[:3] = np.clip(move / self.scale_p, -1.0, 1.0)
        action[3:6] = np.clip(turn / self.scale_r, -1.0, 1.0)
        return action
