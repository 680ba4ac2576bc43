"""Reach-v0: free-space path following (the first VICES task), Cartesian or joint impedance.

## Description
The end effector must follow a circle drawn in the horizontal plane at 20 Hz
while keeping its orientation. There is no contact: this is the task where the
law should be transparent, and where stiff, well-damped gains are expected to
be right. The circle's centre (within 2 cm of the start), radius (5 to 8 cm),
phase and direction are drawn at every reset; one lap takes the episode.

## Action space
``Box(-1, 1)``, laid out as ``[trajectory | stiffness | damping ratio | inertia]``
(the gains slices the mode has; see :mod:`impedance_gym.envs.action_space`).
Cartesian: trajectory is (dx, dy, dz, drx, dry, drz), at most 2 cm and 0.1 rad
per step; gains are 6-vectors (translation then rotation). Joint: one
increment of at most 0.05 rad and one gain per joint.

## Observation space
float32 vector: end-effector position (3, m), orientation as its rotation
matrix's first two columns (6), linear and angular velocity (6), F/T wrench
scaled by (20 N, 2 N·m) (6), virtual-target offset (6 Cartesian, n joint),
joint positions and velocities (joint space only, 2n), normalised gains (3d),
then the task's: path point at the next step minus the end effector (3, m),
path velocity (3, m/s), episode time fraction (1: steps taken / the time limit
``max_episode_steps``, as registered or as given to ``gym.make``).

## Rewards
* ``tracking``: ``-min(|x_ee - p(t)|, 1 m) / 0.05 m`` (weight 1, ``tracking_cost_weight``; the cap only
  bounds the term, an arm 1 m off its path has failed anyway).
* ``orientation``: ``-0.1 * angle from the start orientation / 0.5 rad`` (0.1: ``orientation_cost_weight``).

So a stable step earns at least ``-20 - 0.1 pi / 0.5 = -20.63``
(:meth:`ReachEnv.worst_step_reward`). A step on which the simulation diverges
earns that for itself and for every step it cuts off
(``info["reward/diverged"]``), so diverging never pays better than going on.

## Episode end
Truncated after 100 steps (5 s) by the registration's time limit (another
``max_episode_steps`` given to ``gym.make`` is read by the env: the circle then
takes that many steps); terminated only if the simulation diverges
(``info["sim_unstable"]``). Success is ``info["is_success"]`` at the episode's
last step: the mean tracking error over the whole episode is below 1 cm (it
is False on a diverged step).

The env attribute ``force_limit`` is None (free space, no force limit);
``info["peak_contact_force"]`` is the peak over each step's physics steps of
the true external force on the hand (N; zero in free space, the push under
``set_external_wrench``).

## Arguments
Those of :class:`~impedance_gym.envs.robosuite_env.RobosuiteImpedanceEnv`, plus
``radius_range`` (m, default (0.05, 0.08)). ``inertia_floor`` defaults to None
(free space). ``max_spring_wrench`` defaults to (40 N, 4 N·m) per axis
(40 N·m per joint in joint space): with any K* in the gain bounds, the arm under
pushes up to 20 N and 2 N·m is the designed mass-spring-damper (deflection
F / K*, frequency sqrt(K*/M*); ``docs/physics.md``). ``gain_bounds["M"]`` are
multiples of the arm's own inertia per axis (default 0.75 to 4);
``fixed_gains["M"]`` is in kg and kg·m². Any robosuite arm works
(Panda, Sawyer, IIWA, UR5e, Kinova3, ...).

Reward weights (Gymnasium MuJoCo v5 style; each finite and >= 0, else
:class:`~impedance_gym.control.exceptions.InvalidRewardWeightError`; the sign of a
term is the task's, its weight only scales it, and :meth:`worst_step_reward`,
hence the divergence penalty, follows the weights):

===========================  =======  ============================================================
argument                     default  scales the term
===========================  =======  ============================================================
``tracking_cost_weight``     1.0      ``tracking``: ``-w * min(error, 1 m) / 0.05 m``
``orientation_cost_weight``  0.1      ``orientation``: ``-w * angle / 0.5 rad``
===========================  =======  ============================================================

## Version history
* v0: initial release. Revised in place (nothing depended on it yet, issue 10):
  the virtual target's fixed 5 cm / 0.3 rad bound became the spring-wrench
  bound ``max_spring_wrench``; fluid drag off; M* action relative to the arm's
  inertia; ``peak_contact_force`` and ``force_limit``; the episode length read
  from the time limit; the tracking term capped at 1 m; a divergence penalty;
  only real simulation failures are ``sim_unstable``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..control import so3_log
from .observation_layout import ObservationLayout
from .robosuite_env import RobosuiteImpedanceEnv
from .scenes.reach import ImpedanceReachScene
from .task_terms import interval, reward_weights

SUCCESS_ERROR = 0.01  # m
TRACKING_CAP = 1.0  # m, the largest error the tracking term counts
TRACKING_SCALE = 0.05  # m
ORIENTATION_SCALE = 0.5  # rad


class ReachEnv(RobosuiteImpedanceEnv):
    """Follow a horizontal circle with the end effector; see the module docstring."""

    robosuite_task = ImpedanceReachScene.__name__
    default_inertia_floor = None  # free space: no stiff contact for the delayed force loop to chatter on
    task_observation_layout = ObservationLayout((("path_offset", 3), ("path_velocity", 3), ("time", 1)))

    def _configure_task(
        self,
        radius_range: tuple[float, float] = (0.05, 0.08),
        tracking_cost_weight: float = 1.0,
        orientation_cost_weight: float = 0.1,
    ) -> None:
        self.radius_range = interval("radius_range", radius_range, positive=True)
        self.weights = reward_weights(
            tracking=("tracking_cost_weight", tracking_cost_weight),
            orientation=("orientation_cost_weight", orientation_cost_weight),
        )

    def _reset_task(self) -> None:
        rng = self.np_random
        start, rotation = self._ee_pose()
        self.start_rotation = rotation
        self.radius = float(rng.uniform(*self.radius_range))
        self.phase0 = float(rng.uniform(0, 2 * np.pi))
        self.direction = float(rng.choice([-1.0, 1.0]))
        # The circle passes through a point near the start, so the first target is close.
        near_start = start + rng.uniform(-0.02, 0.02, 3)
        self.center = near_start - self.radius * np.array([np.cos(self.phase0), np.sin(self.phase0), 0.0])
        self.rate = self.direction * 2 * np.pi / (self.episode_steps / self.control_freq)  # one lap per episode
        self.error_sum = 0.0

    def path(self, time: float) -> tuple[np.ndarray, np.ndarray]:
        """Path point (3,) m and velocity (3,) m/s at ``time`` s into the episode."""
        angle = self.phase0 + self.rate * time
        point = self.center + self.radius * np.array([np.cos(angle), np.sin(angle), 0.0])
        velocity = self.radius * self.rate * np.array([-np.sin(angle), np.cos(angle), 0.0])
        return point, velocity

    def _time(self) -> float:
        return self.elapsed_steps / self.control_freq

    def _task_observation(self) -> np.ndarray:
        point, velocity = self.path(self._time() + 1.0 / self.control_freq)
        position, _ = self._ee_pose()
        return np.concatenate((point - position, velocity, [self.elapsed_steps / self.episode_steps]))

    def _tracking_error(self) -> float:
        point, _ = self.path(self._time())
        return float(np.linalg.norm(self._ee_pose()[0] - point))

    def _reward_terms(self) -> dict[str, float]:
        error = self._tracking_error()
        self.error_sum += error
        angle = float(np.linalg.norm(so3_log(self._ee_pose()[1] @ self.start_rotation.T)))
        w = self.weights
        return {
            "tracking": -w["tracking"] * min(error, TRACKING_CAP) / TRACKING_SCALE,
            "orientation": -w["orientation"] * angle / ORIENTATION_SCALE,
        }

    def worst_step_reward(self) -> float:
        """-20.63 by default: the tracking term at its 1 m cap plus the orientation term at pi rad."""
        w = self.weights
        return -w["tracking"] * TRACKING_CAP / TRACKING_SCALE - w["orientation"] * np.pi / ORIENTATION_SCALE

    def _is_success(self) -> bool:
        return self.elapsed_steps > 0 and self.error_sum / self.elapsed_steps < SUCCESS_ERROR

    def _task_info(self) -> dict[str, Any]:
        return {"tracking_error": self._tracking_error()}
