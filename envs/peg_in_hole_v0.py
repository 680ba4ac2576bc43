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

What the gains do (Panda, :class:`~impedance_gym.policies.scripted.PegAlignAndDescend`, fixed gains, seeds 0-19):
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
The factors below are the default weights (see Arguments). Per step, with
``lateral`` the distance of the tip from the true hole axis,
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

Reward weights (Gymnasium MuJoCo v5 style; each finite and >= 0, else
:class:`~impedance_gym.control.exceptions.InvalidRewardWeightError`; the sign of a
term is the task's, its weight only scales it, and :meth:`worst_step_reward`,
hence the divergence penalty, follows the weights):

============================  =======  ============================================================
argument                      default  scales the term
============================  =======  ============================================================
``approach_reward_weight``    0.5      ``approach`` (its limit is ``-w``)
``descent_reward_weight``     0.5      ``descent``
``insertion_reward_weight``   1.0      ``insertion``
``success_reward_weight``     1.0      ``success``
``excess_force_cost_weight``  1.0      ``excess_force`` (its cap is ``-2 w``)
============================  =======  ============================================================

``gain_bounds["M"]`` are multiples of the arm's own inertia per axis (default
0.75 to 4, above the 0.6 inertia floor: the inertia action acts in contact);
``fixed_gains["M"]`` is in kg and kg·m². ``max_spring_wrench`` defaults to
(40 N, 4 N·m) per axis.

:class:`~impedance_gym.policies.scripted.PegAlignAndDescend` is a reference policy (align over the observed hole,
then descend under impedance).

## Oracle: no gap (issue 12)

Measured on today's physics (session 5; 9-point grid, lateral x vertical K* in {150, 500, 1500} N/m,
50 N·m/rad, zeta 1; CMA-ES 30 trials, 12 000 env steps; n = 50 evaluation episodes, seed 0; 265 s)::

    impedance-gym oracle --env impedance_gym/PegInHole-v0 --episodes 50 --select-episodes 10 \
        --search-episodes 4 --budget 12000 --top-k 3 --out runs/oracle/peg

| configuration | success | peak force (N) | time to success (s) |
|---|---|---|---|
| best fixed (K* 150 / 150 / 1500 N/m) | 0.90 [0.80, 0.98] | 218 [188, 250] | 1.59 (n=45) |
| hand schedule | 0.96 [0.90, 1.00] | 219 [189, 249] | 1.79 (n=48) |
| optimised schedule (trial 25; best schedule) | 0.94 [0.86, 1.00] | 295 [202, 415] | 1.61 (n=47) |
| optimised - best fixed (paired) | +0.04 [0, 0.10], 4 %: no gap | +77 [-10, 182]: no gap | +0.02: no gap |

Levers it has (issue 12): axes needing different stiffness (laterally compliant for the chamfer,
vertically stiff to push) and uncertain contact (the hole-position noise); neither makes a single fixed
gain lose, since per-axis fixed gains serve both phases. With the best fixed gains at 0.90 a 20 % gap on
success is out of reach (1.00 would be +11 %), and the
peak force is set by the impacts of robosuite's armature (see PegInHole-v1's spec), not by the gains.
PegInHole-v1 is the version with a gap.

With the oracle's force-aware lines (issue 27; the card's
:class:`~impedance_gym.policies.force_aware.PegGuardedInsert`; the same command with ``--out runs/oracle/peg_traj``;
271 s) it stays a control: best fixed, scripted 0.90 [0.80, 0.98] success; best schedule (optimised, scripted) 0.94
[0.86, 1.00]; best fixed on the force-aware trajectory 0.94 [0.86, 1.00] (peak force 573 N against the scripted
line's 218 N: the family's 42 N press was set for PegInHole-v1); verdict **no gap** on success, peak force and
time to success (``docs/results.md``, "Oracle with a force-aware trajectory").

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
from typing import Any

import mujoco
import numpy as np

from .observation_layout import ObservationLayout
from .robosuite_env import RobosuiteImpedanceEnv
from .scenes.peg_in_hole import (
    FIXTURE_HEIGHT,
    HOLE_DEPTH,
    PEG_WIDTH,
    START_HEIGHT,
    TABLE_TOP,
    ImpedancePegInHoleScene,
    quat_from_matrix,
    rot_z,
)
from .task_terms import capped_excess, in_range, reward_weights

SUCCESS_DEPTH = 0.03  # m
FORCE_LIMIT = 40.0  # N
FORCE_SCALE = 40.0  # N of excess per unit of penalty
FORCE_PENALTY_CAP = 2.0  # the most the force term takes per step
TASK_OBSERVATION = ObservationLayout((("hole_offset", 3), ("depth", 1), ("tilt", 2), ("yaw", 1), ("time", 1)))
"""The task's observation entries (the table in the module docstring)."""
TASK_OBS_DIM = TASK_OBSERVATION.size
POSITION_SCALE = 0.01  # m per observation unit


def _wrap_quarter(angle: float) -> float:
    """``angle`` wrapped to [-pi/4, pi/4): a square looks the same every quarter turn."""
    return float((angle + math.pi / 4) % (math.pi / 2) - math.pi / 4)


class PegInHoleEnv(RobosuiteImpedanceEnv):
    """Insert a square peg into a tight square hole; see the module docstring."""

    robosuite_task = ImpedancePegInHoleScene.__name__
    trajectory_scale = (0.01, 0.05)
    gripper_action = 0.0
    task_observation_layout = TASK_OBSERVATION

    def _configure_task(
        self,
        clearance: float = 0.001,
        chamfer: float = 0.004,
        hole_position_noise: float = 0.002,
        hole_randomisation: float = 0.005,
        hole_yaw_randomisation: float = 0.0,
        hole_yaw_noise: float = 0.0,
        approach_reward_weight: float = 0.5,
        descent_reward_weight: float = 0.5,
        insertion_reward_weight: float = 1.0,
        success_reward_weight: float = 1.0,
        excess_force_cost_weight: float = 1.0,
    ) -> None:
        self.clearance = in_range("clearance", clearance, 0.0, 0.01, low_open=True)
        self.chamfer = in_range("chamfer", chamfer, 0.0, 0.01)
        self.hole_position_noise = in_range("hole_position_noise", hole_position_noise, 0.0, 0.02)
        self.hole_randomisation = in_range("hole_randomisation", hole_randomisation, 0.0, 0.03)
        self.hole_yaw_randomisation = in_range("hole_yaw_randomisation", hole_yaw_randomisation, 0.0, math.pi / 4)
        self.hole_yaw_noise = in_range("hole_yaw_noise", hole_yaw_noise, 0.0, 0.2)
        self.weights = reward_weights(
            approach=("approach_reward_weight", approach_reward_weight),
            descent=("descent_reward_weight", descent_reward_weight),
            insertion=("insertion_reward_weight", insertion_reward_weight),
            success=("success_reward_weight", success_reward_weight),
            excess_force=("excess_force_cost_weight", excess_force_cost_weight),
        )
        self.hole_width = PEG_WIDTH + self.clearance
        self.force_limit = FORCE_LIMIT
        self.excess_force_threshold = FORCE_LIMIT  # where the excess_force term starts, N
        self.robosuite_kwargs = {"clearance": self.clearance, "chamfer": self.chamfer}

    # -- geometry ------------------------------------------------------------------------------------
    @property
    def peg_body_id(self) -> int:
        return self.sim_env.peg_body_id

    @property
    def fixture_body_id(self) -> int:
        return self.sim_env.fixture_body_id

    def place_hole(self, x: float, y: float, yaw: float, height: float = 0.0) -> None:
        """Move the fixture so the hole's axis passes through (x, y) (world, m), turned by ``yaw`` (rad), its top
        ``height`` (m) above the nominal one (the fixture then floats above, or sinks into, the table)."""
        self.hole_yaw = float(yaw)
        self.hole_top = np.array([x, y, TABLE_TOP + FIXTURE_HEIGHT + height])
        self.hole_rotation = rot_z(self.hole_yaw)
        self.model.body_pos[self.fixture_body_id] = (x, y, TABLE_TOP + height)
        self.model.body_quat[self.fixture_body_id] = quat_from_matrix(self.hole_rotation)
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

    def _contact_force(self) -> float:
        """Mean contact force on the tool (the peg) over the last step's physics steps, N (zero right after a
        reset)."""
        return self.arm.mean_contact_force if self.elapsed_steps else 0.0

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
        force = self._contact_force()
        misalignment = min(g["lateral"] / 0.01, 1.0)
        height = max(0.0, -g["depth"])
        w = self.weights
        return {
            "approach": -w["approach"] * g["lateral"] / (g["lateral"] + 0.01),
            "descent": w["descent"] * (1.0 - misalignment) * float(np.clip(1.0 - height / START_HEIGHT, 0.0, 1.0)),
            "insertion": w["insertion"]
            * (float(np.clip(g["depth"] / SUCCESS_DEPTH, 0.0, 1.0)) if g["inside"] else 0.0),
            "success": w["success"] * (1.0 if self._is_success() else 0.0),
            "excess_force": -w["excess_force"]
            * capped_excess(force, self.excess_force_threshold, FORCE_SCALE, FORCE_PENALTY_CAP),
        }

    def worst_step_reward(self) -> float:
        """-2.5 by default: ``approach`` at its ``-approach_reward_weight`` limit and ``excess_force`` at its cap
        (the other terms are >= 0)."""
        return -self.weights["approach"] - self.weights["excess_force"] * FORCE_PENALTY_CAP

    def _is_success(self) -> bool:
        g = self._geometry()
        return g["inside"] and g["depth"] >= SUCCESS_DEPTH

    def _task_info(self) -> dict[str, Any]:
        g = self._geometry()
        return {
            "insertion_depth": g["depth"],
            "lateral_error": g["lateral"],
            "contact_force": self._contact_force(),
            "hole_position": self.hole_top.copy(),
        }
