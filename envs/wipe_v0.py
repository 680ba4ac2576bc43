"""Wipe-v0: surface wiping in continuous contact (VICES's wiping task), with the impedance law in place of OSC.

## Description
robosuite's ``Wipe`` scene: a finger-less wiping tool (12 cm × 5 cm,
robosuite's ``WipingGripper``) on the arm, and a table with a trail of 100
dirt markers (a random walk of 5 mm steps, about 50 cm long). A marker is
wiped when it lies inside the tool's footprint while the tool is in contact
and its underside is pressed below the marker's centre, which takes a real
normal force. robosuite's own ``reward()`` does this bookkeeping at the end
of each step (it runs inside robosuite's step; only its scalar is ignored).
A step with an arm link touching anything, or an arm joint at its limit, wipes
nothing (robosuite's rule). The trail is drawn by robosuite from its ``rng``,
which the base class reseeds from ``self.np_random``. On top of that, the
table height is drawn at every reset, uniform in ``table_height_range``
(±2 cm by default), so the contact height must be found, not memorised.

The normal force must stay in a band, 5 to 15 N by default, and must never
exceed 40 N. That is where the impedance matters:
- a fast landing spikes the force to hundreds of N for a step;
- the underside sinks only a fraction of a millimetre at 10 N;
- while sliding, the tool tilts by a degree or two, which lifts its trailing
  edge.
So markers are wiped mostly where the tool dwells. With the fixed gains,
:class:`~impedance_gym.policies.scripted.WipeSweep` wipes 22 to 58 % of the trail by sweeping a raster,
and all of it by stopping on the nearest marker.

**Contact needs a heavy M*.** The law feeds the measured wrench back with the
gain ``1 - Lambda inv(M*)``, and the sensor reading is one physics step
(2 ms) old. On a stiff contact that loop is stable only for M* above about
Lambda / 2. On the Panda at the table, Lambda is about 44 kg along z and
23 kg along x, counting robosuite's rotor armature. The arm's inertia floor
(:mod:`impedance_gym.control.stability`) keeps M* >= 0.6 Lambda under
force feedback. At the table it raises the suite's default M* to about
53 kg and 3.8 kg·m². Measured without the floor, with ``ft_sensor``,
K*z = 300 N/m and a 3 cm press, holding still:
- M* = 2 kg chattered at the 250 Hz Nyquist rate, 33 ± 39 N;
- 10 kg gave 9.0 ± 5.7 N;
- (20 kg, 2 kg·m²) gave 9.01 ± 0.01 N.

With ``ext_force_source="none"`` there is no floor. The spring force is then
amplified by Lambda / M*.

## Action space
``Box(-1, 1)``, as in every task (:mod:`impedance_gym.envs.action_space`).
Cartesian: a trajectory increment of at most 2 cm and 0.1 rad per step, then
6-D gains. Joint space works too, with one increment and one gain per joint.

## Observation space
float32: the base class's vector (end-effector pose, velocity, F/T wrench,
virtual-target offset, normalised gains; see
:class:`~impedance_gym.envs.robosuite_env.RobosuiteImpedanceEnv`). Then the
task's 12 entries:

| entries | what | units |
|---|---|---|
| 3 | end effector (tool underside centre) relative to the table top's centre | m |
| 1 | normal force from the F/T sensor minus the target, / 10 N | 1 |
| 3 | nearest unwiped marker minus the end effector (zeros once all are wiped) | m |
| 3 | centroid of the unwiped markers minus the end effector (zeros once all are wiped) | m |
| 1 | fraction wiped | 1 |
| 1 | episode time fraction (steps / the time limit's ``max_episode_steps``) | 1 |

The normal force is ``-wrench[2]``: pressing down gives a positive value.

## Rewards
The reward is the sum of these weighted terms (the factors are the default
weights, see Arguments; each term is in
``info["reward/<name>"]``). ``F_n`` is the true normal force, the
simulator's contact force on the tool, positive when pressing. ``|F|`` is the
norm of that contact force.

- ``wiped``: +1 per marker wiped this step (100 in all).
- ``reach``: ``+0.1 * (1 - tanh(d / 5 cm))``, where ``d`` is the distance from
  the end effector to the nearest unwiped marker (the full 0.1 once all are
  wiped).
- ``force_tracking``: ``-0.01 / N * e``, where ``e`` is the distance of
  ``F_n`` outside [5, 15] N, capped at 100 N (-0.05 per step out of contact).
- ``excess_force``: ``-0.05 / N * min(max(0, |F| - 40 N), 100 N)``.
- ``collision``: -1 when an arm link, not the tool, touches anything.

The caps keep an impact or a chattering contact (hundreds of N for a step)
from swamping a return: a stable step costs at most 7
(:meth:`WipeEnv.worst_step_reward`). A step on which the simulation diverges
earns -7 for itself and for every step it cuts off (``info["reward/diverged"]``).

## Episode end
Truncated after 200 steps (10 s) by the registration's time limit. robosuite's
Wipe horizon was 500 steps at 20 Hz. :class:`~impedance_gym.policies.scripted.WipeSweep` (greedy) wipes
the whole trail by step 100 to 125, about half of which it spends levelling
the tool and landing. 200 steps leave a learner room to find the table,
settle the force and cover the trail, and an episode costs 2.5 times less
than at 500 steps. Episodes are terminated only if the simulation diverges
(``info["sim_unstable"]``). Success does not end the episode: after the last
marker, ``reach`` pays its maximum and the force terms still apply.
Success is ``info["is_success"]`` at the episode's last step: every marker is
wiped (robosuite's ``_check_success``), or at least ``success_fraction`` of
them (wiped markers stay wiped, so it cannot be lost; False on a diverged step).

``info`` also carries:
- ``wiped_count`` and ``wiped_fraction``;
- ``normal_force``: ``F_n`` in N;
- ``force_error``: ``F_n - force_target`` in N, where ``force_target`` is the
  band's middle, 10 N. It is given at every step. Use ``in_contact``
  (``F_n > 1 N``, robosuite's contact threshold) to restrict a force-tracking
  RMSE to the steps in contact;
- ``force_band_error``: the distance of ``F_n`` outside the band, N;
- ``table_height``: the table's offset this episode, m;
- ``arm_collision``;
- ``peak_contact_force``: the peak over the step's physics steps of ``|F|``, N
  (the env attribute ``force_limit`` is the limit it is held against).

## Arguments
Those of :class:`~impedance_gym.envs.robosuite_env.RobosuiteImpedanceEnv`,
plus:
- ``table_height_range``: m, default (-0.02, 0.02);
- ``force_band``: N, default (5, 15);
- ``force_limit``: N, default 40;
- ``success_fraction``: default 1.0, in (0, 1].

Reward weights (Gymnasium MuJoCo v5 style; each finite and >= 0, else
:class:`~impedance_gym.control.exceptions.InvalidRewardWeightError`; the sign of a
term is the task's, its weight only scales it, and :meth:`worst_step_reward`,
hence the divergence penalty, follows the weights):

==============================  =======  ============================================================
argument                        default  scales the term
==============================  =======  ============================================================
``wiped_reward_weight``         1.0      ``wiped`` (per marker)
``reach_reward_weight``         0.1      ``reach``
``force_tracking_cost_weight``  0.01     ``force_tracking`` (per N outside the band)
``excess_force_cost_weight``    0.05     ``excess_force`` (per N over the limit)
``collision_cost_weight``       1.0      ``collision``
==============================  =======  ============================================================

``gain_bounds["M"]`` are multiples of the arm's own inertia per axis (default
0.75 to 4: above the 0.6 floor, so the inertia action acts in contact);
``fixed_gains["M"]`` is in kg and kg·m². ``max_spring_wrench`` defaults to
(40 N, 4 N·m) per axis: the spring alone never commands more than the force
limit on an axis.

Any single-arm robosuite robot can be used. The task is tuned and tested on
the Panda.

## Oracle (issue 12): a gap on success, weakly selected

Measured on today's physics (session 5; 9-point grid, lateral x vertical K* in {150, 500, 1500} N/m,
50 N·m/rad, zeta 1; CMA-ES 15 trials, 6 000 env steps; n = 50 evaluation episodes, seed 0; 741 s on 2
cores shared with a training run)::

    impedance-gym oracle --env impedance_gym/Wipe-v0 --episodes 50 --select-episodes 4 \
        --search-episodes 2 --budget 6000 --top-k 2 --out runs/oracle/wipe

| configuration | success | force RMSE (N) | peak force (N) |
|---|---|---|---|
| best fixed (K* 1500 / 1500 / 150 N/m) | 0.60 [0.46, 0.74] | 16.3 [11.6, 21.2] | 147 [116, 183] |
| hand schedule | 0.64 [0.50, 0.78] | 10.2 [7.4, 13.4] | 109 [88, 133] |
| optimised schedule (trial 1; best schedule) | 0.84 [0.74, 0.94] | 11.6 [7.8, 16.5] | 116 [96, 137] |
| optimised - best fixed (paired) | +0.24 [0.12, 0.38], 40 %: gap | -4.6 [-9.5, 0.0]: no gap | -31 [-69, 3]: no gap |

Levers it has (issue 12): uncertain contact (the table height, ±2 cm), a hard force limit (40 N) and
axes needing different stiffness (normal against tangential); the trade-off does not change within the
episode by design (one long contact). Read the table as preliminary: the fixed gains were chosen on 4
selection episodes, where several grid points
tied at success 1.0 (broken by return); the chosen one reached 0.60 on the evaluation episodes. A
finer selection could well find fixed gains that close the gap; Wipe-v1 is the version built for one.

## Oracle with the force-aware trajectory (issue 27): a trajectory gap

The same command, with the oracle's force-aware lines (:class:`~impedance_gym.policies.force_aware.
WipeGuardedAdmittance`, searched jointly with the fixed gains, and with the schedule, each with the 6 000-step
budget; 611 s on 2 cores shared with other work)::

    impedance-gym oracle --env impedance_gym/Wipe-v0 --episodes 50 --select-episodes 4 \
        --search-episodes 2 --budget 6000 --top-k 2 --out runs/oracle/wipe_traj

| configuration | success | force RMSE (N) | peak force (N) |
|---|---|---|---|
| best fixed (K* 1500 / 1500 / 150 N/m, zeta 1), scripted | 0.60 [0.46, 0.74] | 18.7 [13.2, 25.0] | 155 [124, 188] |
| optimised schedule (trial 1), scripted | 0.84 [0.74, 0.94] | 11.6 [7.8, 16.5] | 116 [96, 137] |
| best fixed (K* 848 / 848 / 368 N/m, zeta 1.28), force-aware | **0.98** [0.94, 1] | 4.5 [4.3, 4.7] | 49 [47, 52] |
| optimised schedule (trial 0), force-aware | 0.98 [0.94, 1] | 3.4 [3.2, 3.6] | 48 [46, 50] |
| optimised, scripted - best fixed, force-aware (paired) | -0.14 [-0.24, -0.06] | +7.1 [3.3, 11.9] | +67 [46, 88] |
| verdict | **trajectory gap** | **trajectory gap** | **trajectory gap** |

Fixed gains on a trajectory that lands guarded and regulates the normal force through the target wipe in 98 %
of the episodes; Wipe-v0's gap was the scripted trajectory's, on every headline metric.

## Version history
* v0: initial release. Revised in place (nothing depended on it yet, issue 10):
  the virtual target's fixed offset bound became the spring-wrench bound
  ``max_spring_wrench``; fluid drag off; M* action relative to the arm's
  inertia (``gain_bounds["M"]`` are ratios); ``peak_contact_force`` and the
  ``force_limit`` attribute; the episode length read from the time limit; a
  divergence penalty; only real simulation failures are ``sim_unstable``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import mujoco
import numpy as np
from robosuite.environments.manipulation.wipe import DEFAULT_WIPE_CONFIG

from ..control.exceptions import InvalidTaskArgumentError
from .observation_layout import ObservationLayout
from .robosuite_env import RobosuiteImpedanceEnv
from .task_terms import band_distance, capped_excess, in_range, interval, reward_weights

REACH_LENGTH = 0.05  # m, the tanh scale of the reach term
PENALTY_CAP = 100.0  # N, the largest force excess either force term counts
CONTACT_THRESHOLD = 1.0  # N, robosuite's Wipe contact_threshold


class WipeEnv(RobosuiteImpedanceEnv):
    """Wipe the dirt trail off the table with a controlled normal force; see the module docstring."""

    robosuite_task = "Wipe"
    # reward_shaping=False skips robosuite's dense-reward loops; markers are wiped either way.
    robosuite_kwargs: ClassVar[Mapping[str, Any]] = {
        "reward_shaping": False,
        "task_config": {**DEFAULT_WIPE_CONFIG, "early_terminations": False},
    }
    gripper_action = None  # the wiping tool has no actuated dof
    task_observation_layout = ObservationLayout(
        (("table_offset", 3), ("normal_force_error", 1), ("nearest_marker", 3), ("marker_centroid", 3),
         ("wiped_fraction", 1), ("time", 1))
    )  # fmt: skip

    # -- task hooks ------------------------------------------------------------------------------
    def _configure_task(
        self,
        table_height_range: tuple[float, float] = (-0.02, 0.02),
        force_band: tuple[float, float] = (5.0, 15.0),
        force_limit: float = 40.0,
        success_fraction: float = 1.0,
        wiped_reward_weight: float = 1.0,
        reach_reward_weight: float = 0.1,
        force_tracking_cost_weight: float = 0.01,
        excess_force_cost_weight: float = 0.05,
        collision_cost_weight: float = 1.0,
    ) -> None:
        self.table_height_range = interval("table_height_range", table_height_range, within=(-0.1, 0.1))
        band_low, band_high = self.force_band = interval("force_band", force_band, within=(0.0, np.inf))
        self.force_target = 0.5 * (band_low + band_high)
        if not (np.isfinite(force_limit) and force_limit > band_high):  # relative to the band: not a fixed range
            raise InvalidTaskArgumentError(
                f"force_limit must exceed the force band's upper end {band_high} N, got {force_limit!r}"
            )
        self.force_limit = float(force_limit)
        self.success_fraction = in_range("success_fraction", success_fraction, 0.0, 1.0, low_open=True)
        self.weights = reward_weights(
            wiped=("wiped_reward_weight", wiped_reward_weight),
            reach=("reach_reward_weight", reach_reward_weight),
            force_tracking=("force_tracking_cost_weight", force_tracking_cost_weight),
            excess_force=("excess_force_cost_weight", excess_force_cost_weight),
            collision=("collision_cost_weight", collision_cost_weight),
        )

    def _setup_scene(self) -> None:
        """Ids and geometry read once from the compiled scene (it is never rebuilt: hard_reset=False)."""
        m, se = self.model, self.sim_env
        self._table_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "table")
        table_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table_collision")
        self._table_half_height = float(m.geom_size[table_geom, 2])
        self._table_base_pos = m.body_pos[self._table_body].copy()
        markers = se.model.mujoco_arena.markers
        self._marker_index = {marker.root_body: i for i, marker in enumerate(markers)}
        self._marker_bodies = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, marker.root_body) for marker in markers]
        )
        self.num_markers = len(markers)
        arm_geoms = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in se.robots[0].robot_model.contact_geoms]
        self._arm_geom_mask = np.zeros(m.ngeom, dtype=bool)
        self._arm_geom_mask[arm_geoms] = True

    def _reset_task(self) -> None:
        if not hasattr(self, "_table_body"):
            self._setup_scene()
        m, d = self.model, self.data
        self.table_height = float(self.np_random.uniform(*self.table_height_range))
        m.body_pos[self._table_body] = self._table_base_pos + np.array([0.0, 0.0, self.table_height])
        mujoco.mj_kinematics(m, d)  # markers are the table's children: they move with it
        self.table_top = d.xpos[self._table_body] + np.array([0.0, 0.0, self._table_half_height])
        # What the observation (and a policy) is told the top is: the true one here; Wipe-v1 tells the nominal one.
        self.observed_table_top = self._observed_table_top()
        self.marker_positions = d.xpos[self._marker_bodies].copy()
        self.wiped = np.zeros(self.num_markers, dtype=bool)
        self._synced = 0
        self._rewarded = 0
        _, rotation = self._ee_pose()
        # The tool flat on the table (its z down), keeping the start yaw: what a wiper aims for.
        x_axis = rotation[:, 0] - rotation[2, 0] * np.array([0.0, 0.0, 1.0])
        x_axis /= np.linalg.norm(x_axis)
        z_axis = np.array([0.0, 0.0, -1.0])
        self.flat_rotation = np.column_stack((x_axis, np.cross(z_axis, x_axis), z_axis))

    def _observed_table_top(self) -> np.ndarray:
        """The table top's centre as the observation gives it, m (3,): the true one (Wipe-v1: the nominal one)."""
        return self.table_top.copy()

    def _sync_wiped(self) -> int:
        """Mirror robosuite's list of wiped markers into ``self.wiped``; returns the count."""
        wiped_list = self.sim_env.wiped_markers
        for marker in wiped_list[self._synced :]:
            self.wiped[self._marker_index[marker.root_body]] = True
        self._synced = len(wiped_list)
        return self._synced

    def _forces(self) -> tuple[float, float]:
        """True normal force (N, pressing positive) and contact-force norm (N)."""
        force = self._truth.measure(self._ee_pose()[0])[:3]
        return float(-force[2]), float(np.linalg.norm(force))

    def _arm_collision(self) -> bool:
        d = self.data
        if d.ncon == 0:
            return False
        return bool(self._arm_geom_mask[d.contact.geom[: d.ncon]].any())

    def _remaining(self) -> np.ndarray:
        return self.marker_positions[~self.wiped]

    def _task_observation(self) -> np.ndarray:
        self._sync_wiped()
        position, _ = self._ee_pose()
        # The markers lie on the table: observed on the observed top (the same as the true one in v0).
        remaining = self._remaining() - (self.table_top - self.observed_table_top)
        if len(remaining):
            offsets = remaining - position
            nearest = offsets[np.argmin(np.einsum("ij,ij->i", offsets, offsets))]
            centroid = remaining.mean(axis=0) - position
        else:
            nearest = centroid = np.zeros(3)
        measured_normal = -float(getattr(self, "_last_ee_wrench", np.zeros(6))[2])
        return np.concatenate(
            (
                position - self.observed_table_top,
                [(measured_normal - self.force_target) / 10.0],
                nearest,
                centroid,
                [self.wiped.mean()],
                [self.elapsed_steps / self.episode_steps],
            )
        )

    def _nearest_distance(self) -> float:
        remaining = self._remaining()
        if not len(remaining):
            return 0.0
        return float(np.sqrt(np.min(np.sum((remaining - self._ee_pose()[0]) ** 2, axis=1))))

    def _band_error(self, normal: float) -> float:
        return band_distance(normal, *self.force_band)

    def _reward_terms(self) -> dict[str, float]:
        count = self._sync_wiped()
        new = count - self._rewarded
        self._rewarded = count
        normal, magnitude = self._forces()
        w = self.weights
        return {
            "wiped": w["wiped"] * new,
            "reach": w["reach"] * (1.0 - np.tanh(self._nearest_distance() / REACH_LENGTH)),
            "force_tracking": -w["force_tracking"] * min(self._band_error(normal), PENALTY_CAP),
            "excess_force": -w["excess_force"] * capped_excess(magnitude, self.force_limit, cap=PENALTY_CAP),
            "collision": -w["collision"] * float(self._arm_collision()),
        }

    def worst_step_reward(self) -> float:
        """-7 by default: both force terms at their 100 N cap and a collision (the other terms are >= 0)."""
        w = self.weights
        return -(w["force_tracking"] + w["excess_force"]) * PENALTY_CAP - w["collision"]

    def _is_success(self) -> bool:
        return self._sync_wiped() >= self.success_fraction * self.num_markers - 1e-9

    def _task_info(self) -> dict[str, Any]:
        count = self._sync_wiped()
        normal, _ = self._forces()
        return {
            "wiped_count": count,
            "wiped_fraction": count / self.num_markers,
            "normal_force": normal,
            "force_error": normal - self.force_target,
            "force_band_error": self._band_error(normal),
            "in_contact": normal > CONTACT_THRESHOLD,
            "table_height": self.table_height,
            "arm_collision": self._arm_collision(),
        }
