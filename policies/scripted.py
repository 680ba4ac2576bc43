"""Scripted virtual-trajectory baselines: fixed-gain performance of every task, without RL.

Each baseline moves the virtual trajectory by a hand-written rule and leaves
the gains at the env's fixed gains (``layout.encode`` with no gain given; in
a variable mode they are clipped to the bounds; PegInHole's hold a unit value).
Every baseline has one interface: :meth:`ScriptedPolicy.reset` at the start of
each episode (after the env's reset; it clears whatever the baseline keeps
between steps: PegInHole's phase, Wipe's landing and raster), and
:meth:`ScriptedPolicy.predict`, SB3's ``predict(obs, state, episode_start,
deterministic) -> (action, None)`` (the float64 :meth:`ScriptedPolicy.action`
cast to float32). Baselines read the observation through the env's named slices
(``env.unwrapped.observation_layout``) or what they need from ``env.unwrapped``
(a single, unvectorised env), never anything the policy could not know
(UnitMass's baseline uses the surface *estimate*, not the true surface;
PegInHole's reads only the observation).

A task plugs its baseline in with its card's ``scripted_policy`` (``"module:Class"``, imported when
asked for; :class:`~impedance_gym.envs.task_card.TaskCard`) and a class taking the env.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from ..control import so3_log
from ..control.exceptions import ImpedanceGymError
from ..envs.peg_in_hole_v0 import POSITION_SCALE, SUCCESS_DEPTH
from ..envs.robosuite_env import WRENCH_SCALE
from ..envs.scenes.peg_in_hole import HOLE_DEPTH
from ..envs.task_card import find_card, task_cards


class NoScriptedPolicyError(ImpedanceGymError, ValueError):
    """No scripted baseline is registered for this env id."""


class ScriptedPolicy:
    """Base of the scripted baselines: ``predict`` returns :meth:`action` for the observation and the env's state.

    Args:
        env: the (single) env the policy acts in; ``env.unwrapped.layout`` is its action layout.
    """

    def __init__(self, env: gym.Env) -> None:
        self.env = env
        self.unwrapped = env.unwrapped
        self.layout = self.unwrapped.layout

    def reset(self) -> None:
        """Called at the start of each episode, after the env's reset; a baseline with state between steps clears it."""

    def action(self, obs: np.ndarray) -> np.ndarray:
        """The action for observation ``obs`` and the env's current state, float64 (layout.size,)."""
        raise NotImplementedError

    def predict(
        self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        return self.action(obs).astype(np.float32), None


class UnitMassApproachPress(ScriptedPolicy):
    """UnitMass-v0: move the goal to ``estimate + F / K*``, at full speed, then slowly near the surface.

    The goal is the surface estimate plus the spring deflection that gives the
    middle of the force band at the stiffness in force (``env.gains_in_force()``,
    read at every step, so held or scheduled gains re-plan it). It moves at the largest
    increment until ``margin_sigmas`` standard deviations of the estimate's
    error before the estimate, then at ``slow_speed`` so the impact stays
    below the force limit. It succeeds when the estimate is within about
    ``band half-width / K*`` of the truth: in about 40 % of the episodes at the
    default 300 N/m, and more the softer K* (``docs/results.md``).

    Args:
        env: a UnitMass-v0 env.
        slow_speed: approach speed near the surface, m/s.
        margin_sigmas: where the slow approach starts, in standard deviations of the estimate's error.
    """

    def __init__(self, env: gym.Env, slow_speed: float = 0.2, margin_sigmas: float = 2.0) -> None:
        super().__init__(env)
        self.slow_speed = float(slow_speed)
        self.margin_sigmas = float(margin_sigmas)

    def action(self, obs: np.ndarray) -> np.ndarray:
        env, state = self.unwrapped, self.unwrapped.state
        estimate, goal = state["surface_estimate"], state["goal"]
        target = estimate + float(np.mean(env.force_band)) / float(env.gains_in_force()["K"][0])
        slow_from = estimate - self.margin_sigmas * env.surface_noise
        step = env.max_increment if goal < slow_from else self.slow_speed / env.control_freq
        increment = float(np.clip(target - goal, -step, step))
        return self.layout.encode(trajectory=np.array([increment / env.max_increment]))


class UnitMassGuardedPress(ScriptedPolicy):
    """UnitMass-v1: a guarded move, then the goal ``F / K*`` past where the body touched.

    Full speed until ``margin_sigmas`` standard deviations of the estimate's error before the estimate, then
    ``creep_speed`` until the observed force (reading or step peak) exceeds ``contact_threshold``; from then
    on the goal is the position observed at that step plus the deflection that gives the middle of the force
    band through the spring at the stiffness in force (``env.gains_in_force()``, read at every step, so held or
    scheduled gains re-plan it) in series with the wall (``wall_stiffness``). Where it touches does not depend
    on the gains (unlike v0's press, planned from the estimate).

    Args:
        env: a UnitMass-v1 env.
        creep_speed: speed of the guarded approach, m/s.
        margin_sigmas: where the guarded approach starts, in standard deviations of the estimate's error.
        contact_threshold: observed force that ends the guarded approach, N.
    """

    def __init__(
        self, env: gym.Env, creep_speed: float = 0.05, margin_sigmas: float = 2.5, contact_threshold: float = 0.5
    ) -> None:
        super().__init__(env)
        self.creep_speed = float(creep_speed)
        self.margin_sigmas = float(margin_sigmas)
        self.contact_threshold = float(contact_threshold)
        layout = self.unwrapped.observation_layout
        self._position, self._force, self._peak = (layout[k].start for k in ("position", "force", "peak_force"))
        self.touched_at: float | None = None

    def reset(self) -> None:
        self.touched_at = None

    def action(self, obs: np.ndarray) -> np.ndarray:
        env, state = self.unwrapped, self.unwrapped.state
        goal = state["goal"]
        if self.touched_at is None and max(obs[self._force], obs[self._peak]) > self.contact_threshold:
            self.touched_at = float(obs[self._position])
        if self.touched_at is None:
            slow_from = state["surface_estimate"] - self.margin_sigmas * env.surface_noise
            increment = env.max_increment if goal < slow_from else self.creep_speed / env.control_freq
            if goal < slow_from:
                increment = min(increment, slow_from - goal)
        else:
            compliance = 1.0 / float(env.gains_in_force()["K"][0]) + 1.0 / env.wall_stiffness  # spring, wall in series
            target = self.touched_at + float(np.mean(env.force_band)) * compliance
            increment = float(np.clip(target - goal, -env.max_increment, env.max_increment))
        return self.layout.encode(trajectory=np.array([increment / env.max_increment]))


class ReachPathFollower(ScriptedPolicy):
    """Reach-v0: put the virtual target on the path point of the next step; hold the orientation.

    Cartesian space only: the translational increment is the distance from
    the current virtual target to the next path point, in units of the env's
    ``trajectory_scale`` (clipped); the rotational increment is zero, so the
    target keeps the start orientation.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        if self.unwrapped.space_name != "cartesian":
            raise ValueError("ReachPathFollower needs space='cartesian'")

    def action(self, obs: np.ndarray) -> np.ndarray:
        env = self.unwrapped
        point, _ = env.path((env.elapsed_steps + 1) / env.control_freq)
        increment = (point - env.arm.target.position) / env.trajectory_scale[0]
        trajectory = np.concatenate((np.clip(increment, -1.0, 1.0), np.zeros(3)))
        return self.layout.encode(trajectory=trajectory)


class DoorHookAndPull(ScriptedPolicy):
    """Door-v0: hook the handle from above and pull along the door's arc (:func:`door_hook_and_pull`), its gain
    slices at ``gains`` (physical units, as in :meth:`ActionLayout.encode`) or else the fixed gains.

    Raises:
        ValueError: the env is not Cartesian (at the first action).
    """

    def __init__(self, env: gym.Env, gains: Mapping[str, Any] | None = None) -> None:
        super().__init__(env)
        self.gains = None if gains is None else dict(gains)

    def action(self, obs: np.ndarray) -> np.ndarray:
        return door_hook_and_pull(self.env, self.gains)


def door_hook_and_pull(env: gym.Env, gains: Mapping[str, Any] | None = None) -> np.ndarray:
    """A hand-written Cartesian policy for Door-v0 (no latch): hook the handle from above and pull along the arc.

    :class:`DoorHookAndPull`'s action. The phase is read from the state alone (the policy keeps no memory). The
    hook point lies 4 cm behind the handle site (between the bar and the
    panel) and 1 cm above it, so the closed fingertips reach 2 cm down the
    back of the bar and the hand clears its top by about 1 cm.

    1. above: move to 8 cm above the hook point;
    2. lower: once within 1.5 cm of it horizontally, descend to the hook
       point (at half speed for the last 4 cm);
    3. pull: once there (or once the door has moved), move the target along
       the door's arc about the hinge axis, 0.1 rad ahead of the current
       angle, up to 0.36 rad (short of the 0.4 rad stop).

    Throughout, the hand's yaw follows the panel, so its long side stays
    parallel to the door. The gains the mode decodes take their values from
    ``gains`` (physical units, keys ``K``, ``damping_ratio``, ``M``, as in
    :meth:`ActionLayout.encode`), or else the fixed gains.

    Args:
        env: a Cartesian DoorEnv, or a wrapper of one.

    Returns:
        The action, float64, shape ``env.action_space.shape``.

    Raises:
        ValueError: not Cartesian, or ``gains`` holds a gain the mode does not decode.
    """
    door = env.unwrapped
    if door.space_name != "cartesian":
        raise ValueError("DoorHookAndPull needs a Cartesian DoorEnv")
    position, _ = door._ee_pose()
    target = door.arm.target
    normal = door.door_normal()
    up = np.array([0.0, 0.0, 1.0])
    hook = door.handle_position() - 0.04 * normal + 0.01 * up
    angle = door.hinge_angle
    offset = position - hook
    lateral = float(np.linalg.norm(offset - offset[2] * up))
    speed = 1.0
    if angle > 0.03 or (lateral < 0.03 and offset[2] < 0.02):  # hooked (or the door already moving): pull
        anchor, axis = door.hinge_axis_point()
        step = min(0.36, angle + 0.1) - angle
        arm = hook - anchor
        rotated = (
            arm * np.cos(step) + np.cross(axis, arm) * np.sin(step) + axis * np.dot(axis, arm) * (1 - np.cos(step))
        )
        goal = anchor + rotated
    elif lateral < 0.015 or (lateral < 0.03 and offset[2] < 0.06):  # above the gap: lower, slowly at the end
        goal = hook
        speed = 1.0 if offset[2] > 0.04 else 0.5
    else:
        goal = hook + 0.08 * up
    # Yaw: turn the hand's long (x) axis onto the panel's horizontal tangent.
    long_axis = target.rotation[:, 0].copy()
    long_axis[2] = 0.0
    tangent = np.cross(up, normal)
    if np.dot(long_axis, tangent) < 0:
        tangent = -tangent
    yaw = float(np.arctan2(np.cross(long_axis, tangent)[2], np.dot(long_axis, tangent)))
    scale_p, scale_r = door.trajectory_scale
    trajectory = np.zeros(6)
    trajectory[:3] = np.clip((goal - target.position) / scale_p, -speed, speed)
    trajectory[5] = np.clip(yaw / scale_r, -1.0, 1.0)
    return door.layout.encode(trajectory, **(gains or {}))


class WipeSweep(ScriptedPolicy):
    """Wipe-v0: a fixed-gains wiping heuristic that uses the env's internals, as a baseline and a solvability check.

    It turns the tool flat and hovers 4 cm above its first goal until the tool
    is level within 1.5°. Then it lands at 3 mm per step and presses down: it
    puts the virtual target ``force / K*z`` below the table top, so the spring
    gives about ``force``. Then it sweeps, either toward the nearest unwiped
    marker (``"greedy"``) or over a boustrophedon raster of the dirt area
    (``"raster"``). In the plane it moves at most ``speed`` per step and changes
    that step by at most 4 mm per step. Use it with ``gains="fixed"`` and the
    Cartesian space. It plans its raster at an episode's first step (``env.elapsed_steps == 0``, or after
    :meth:`reset`), for that episode's table.

    With ``depth`` set (:class:`WipeNominalSweep`, Wipe-v1's baseline) it plans
    on the *observed* top only (``env.observed_table_top``: Wipe-v1's nominal
    top, not the true one), puts its goal ``depth`` below it whatever K*z is,
    and counts itself landed once the F/T sensor's normal force in the
    observation exceeds ``contact_force``: the position-planned trajectory of
    classic impedance control, whose contact force the gains must regulate.

    Args:
        env: a Wipe-v0 or Wipe-v1 env.
        mode: ``"greedy"`` or ``"raster"``.
        force: the pressing force aimed for, N (ignored with ``depth``).
        speed: the largest virtual-target move per step, m.
        depth: None (v0: the goal ``force / K*z`` below the observed top, landed by position) or the goal's
            depth below the observed top, m.
        contact_force: with ``depth``, the observed normal force (N) that counts as landed.

    Raises:
        ValueError: another mode, or a depth that is not positive and finite.
    """

    def __init__(
        self,
        env: gym.Env,
        mode: str = "greedy",
        force: float = 10.0,
        speed: float = 0.012,
        depth: float | None = None,
        contact_force: float = 2.0,
    ) -> None:
        if mode not in ("greedy", "raster"):
            raise ValueError(f"mode must be 'greedy' or 'raster', got {mode!r}")
        if depth is not None and not (np.isfinite(depth) and depth > 0):
            raise ValueError(f"depth must be positive and finite (m) or None, got {depth!r}")
        super().__init__(env)
        self.mode, self.force, self.speed = mode, float(force), float(speed)
        self.depth = None if depth is None else float(depth)
        self.contact_force = float(contact_force)
        wrench = self.unwrapped.observation_layout["wrench"]
        self._normal_index = wrench.start + 2  # obs holds wrench / WRENCH_SCALE; F_n = -F_z
        self.slow_height, self.landing_speed, self.max_landing_tilt = 0.04, 0.003, 1.5  # m, m per step, degrees
        self.max_step_change = 0.004  # m per step, per step
        self.approach_speed = np.inf  # m per step: the largest descent above slow_height (v0: the action's bound)
        self._waypoints: list[np.ndarray] = []
        self._landed = False
        self._last_step = np.zeros(2)

    def reset(self) -> None:
        """Start a new episode: the next action plans the raster for its table."""
        self._waypoints = []
        self._landed = False
        self._last_step = np.zeros(2)

    def _plan(self) -> None:
        """Plan the raster for this episode's table."""
        env = self.unwrapped
        self._landed = False
        self._last_step = np.zeros(2)
        centre = env.observed_table_top
        # robosuite draws the trail within coverage_factor of the table's half size, less half a line width.
        config = env.sim_env.task_config
        half_x = 0.5 * config["table_full_size"][0] * config["coverage_factor"] - config["line_width"] / 2
        half_y = 0.5 * config["table_full_size"][1] * config["coverage_factor"] - config["line_width"] / 2
        # The tool's long side (12 cm) lies along its x axis; lanes run across it, 9 cm apart.
        long_axis = env.flat_rotation[:, 0]
        across = np.cross([0.0, 0.0, 1.0], long_axis)
        half_long = abs(long_axis[:2]) @ (half_x, half_y)
        half_across = abs(across[:2]) @ (half_x, half_y) - 0.02
        lanes = np.arange(-half_long + 0.04, half_long - 0.04 + 1e-9, 0.09)
        if len(lanes) == 0 or lanes[-1] < half_long - 0.06:
            lanes = np.append(lanes, half_long - 0.04)
        self._waypoints = []
        for i, offset in enumerate(lanes):
            ends = (-half_across, half_across) if i % 2 == 0 else (half_across, -half_across)
            for end in ends:
                self._waypoints.append(centre[:2] + offset * long_axis[:2] + end * across[:2])

    def action(self, obs: np.ndarray) -> np.ndarray:
        env = self.unwrapped
        if env.elapsed_steps == 0 or not self._waypoints:
            self._plan()
        target = env.arm.target
        position, rotation = env._ee_pose()
        action = np.zeros(env.action_space.shape)
        scale_p, scale_r = env.trajectory_scale
        action[3:6] = np.clip(so3_log(env.flat_rotation @ target.rotation.T) / scale_r, -1, 1)
        top = env.observed_table_top  # v0: the true top; v1: the nominal one
        goal = np.empty(3)
        if self.depth is None:
            goal[2] = top[2] - self.force / float(env.gains_in_force()["K"][2])
        else:
            goal[2] = top[2] - self.depth
        if self.mode == "greedy":
            remaining = env._remaining()
            if len(remaining):
                goal[:2] = remaining[np.argmin(np.sum((remaining[:, :2] - position[:2]) ** 2, axis=1)), :2]
            else:
                goal[:2] = target.position[:2]
        else:
            goal[:2] = self._waypoints[0]
            if self._landed and len(self._waypoints) > 1 and np.linalg.norm(target.position[:2] - goal[:2]) < 0.005:
                self._waypoints.pop(0)
                goal[:2] = self._waypoints[0]
        if self.depth is None:
            self._landed = self._landed or position[2] - top[2] < 0.003
        else:  # the top is not known: landed once the F/T sensor reads the contact
            self._landed = self._landed or -float(obs[self._normal_index]) * WRENCH_SCALE[2] > self.contact_force
        tilted = -rotation[2, 2] < np.cos(np.radians(self.max_landing_tilt))  # a tilted tool lands on an edge
        if not self._landed and (tilted or np.linalg.norm(goal[:2] - target.position[:2]) > 0.01):
            goal[2] = max(goal[2], top[2] + self.slow_height)  # hover to the first goal, flat, then land
        step = goal - target.position
        step[:2] = np.clip(step[:2], -self.speed, self.speed)
        # Land softly (an impact spikes the force): below slow_height, descend at most landing_speed per step.
        height = target.position[2] - top[2]
        step[2] = max(step[2], min(self.slow_height - height, 0.0) - self.landing_speed, -self.approach_speed)
        # Turn smoothly in the plane: a sudden turn of the virtual target saturates the joint torques.
        change = np.clip(step[:2] - self._last_step, -self.max_step_change, self.max_step_change)
        step[:2] = self._last_step = self._last_step + change
        action[:3] = np.clip(step / scale_p, -1, 1)
        return action


class WipeNominalSweep(WipeSweep):
    """Wipe-v1: :class:`WipeSweep` planned on the nominal table top, its goal ``depth`` (default 2.5 cm) below it.

    The pressing force is then K*z times the penetration ``depth + e``, with ``e`` the table's unknown offset
    (:mod:`impedance_gym.envs.wipe_v1`); only the gains can keep it in the band.
    """

    def __init__(
        self,
        env: gym.Env,
        mode: str = "greedy",
        speed: float = 0.012,
        depth: float = 0.025,
        slow_height: float = 0.06,
        landing_speed: float = 0.002,
        approach_speed: float = 0.006,
    ) -> None:
        super().__init__(env, mode=mode, speed=speed, depth=depth)
        self.slow_height, self.landing_speed = float(slow_height), float(landing_speed)
        self.approach_speed = float(approach_speed)


class PegAlignAndDescend(ScriptedPolicy):
    """PegInHole-v0 (Cartesian): align over the *observed* hole, then descend under impedance.

    It reads only the observation (the noisy hole estimate, the peg's tilt and yaw,
    the virtual-target offset) and works in every gains mode, holding any gain
    slices at ``gain_action`` (unit coordinates).

    1. Align: the virtual target goes over the observed hole at the start height,
       upright and turned to the observed yaw, plus an integral term on the tip's
       remaining error (low stiffness leaves the arm short of its target: joint
       friction). The phase ends once the tip is within ``align_tolerance`` of the
       observed axis, or after ``align_steps`` steps.
    2. Descend: the lateral target is frozen and the target is lowered towards
       ``goal_depth`` (3.5 cm) below the observed hole top, ``descent_rate`` per step, slowing to
       ``contact_rate`` within ``slow_zone`` of the top. The impedance and the
       chamfer do the rest; there is no search.

    Args:
        env: the (possibly wrapped) PegInHole env, Cartesian space.
        descent_rate, contact_rate: m per step.
        slow_zone: m above the hole's top.
        align_tolerance: m.
        align_steps: the most steps spent aligning.
        gain_action: value of every gain slice of the action, in [-1, 1].
        goal_depth: m below the observed hole top that the descent aims for.
    """

    def __init__(self, env: gym.Env, descent_rate: float = 0.005, contact_rate: float = 0.002,
                 slow_zone: float = 0.01, align_tolerance: float = 0.001, align_steps: int = 30,
                 gain_action: float = 0.0, goal_depth: float = SUCCESS_DEPTH + 0.005) -> None:  # fmt: skip
        base = env.unwrapped
        if base.space_name != "cartesian":
            raise ValueError("PegAlignAndDescend needs space='cartesian'")
        super().__init__(env)
        self.offset_slice = base.observation_layout["target_offset"]
        self.task_slice = base.observation_layout["task"]
        self.task_entries = base.task_observation_layout.slices()
        self.scale_p, self.scale_r = base.trajectory_scale
        self.action_dim = base.action_space.shape[0]
        self.descent_rate, self.contact_rate, self.slow_zone = descent_rate, contact_rate, slow_zone
        self.align_tolerance, self.align_steps, self.gain_action = align_tolerance, align_steps, gain_action
        self.goal_depth = goal_depth
        self.reset()

    def reset(self) -> None:
        """Start a new episode (phase 1)."""
        self.descending = False
        self.steps = 0
        self.bias = np.zeros(2)

    def action(self, obs: np.ndarray) -> np.ndarray:
        task, entries = np.asarray(obs[self.task_slice], dtype=float), self.task_entries
        to_hole = task[entries["hole_offset"]] * POSITION_SCALE  # observed hole top minus tip, m
        (axis_x, axis_y), (yaw_error,) = task[entries["tilt"]], task[entries["yaw"]]
        offset = np.asarray(obs[self.offset_slice], dtype=float)  # virtual target minus measured pose (pos, rot)
        self.steps += 1
        if not self.descending:
            if np.hypot(*to_hole[:2]) < self.align_tolerance or self.steps > self.align_steps:
                self.descending = True
            else:
                self.bias += 0.3 * to_hole[:2]
        move = np.zeros(3)
        if self.descending:
            goal_z = to_hole[2] - self.goal_depth  # relative to the tip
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


class PegAlignAndDescendV1(PegAlignAndDescend):
    """PegInHole-v1: :class:`PegAlignAndDescend` planned from the nominal hole height it observes.

    It approaches at ``descent_rate`` (7.5 mm per step) until ``slow_zone`` (1.3 cm) above the observed
    (nominal) top, 3 mm above the highest the hidden top can be, then goes on at a fixed ``contact_rate``
    (0.75 mm per step) through the uncertain zone towards a goal ``goal_depth`` (5.5 cm) below the nominal top:
    0.5 cm below the floor of the lowest hole, so every hole is bottomed and the spring presses on the floor,
    ``K*z`` times 0.5 to 2.5 cm (by the hidden height).
    Arguments as :class:`PegAlignAndDescend`.
    """

    def __init__(self, env: gym.Env, descent_rate: float = 0.0075, contact_rate: float = 0.0005,
                 slow_zone: float = 0.013, goal_depth: float = 0.0567, **kwargs: Any) -> None:  # fmt: skip
        super().__init__(env, descent_rate=descent_rate, contact_rate=contact_rate, slow_zone=slow_zone,
                         goal_depth=goal_depth, **kwargs)  # fmt: skip


class FeederGuardedInsert(ScriptedPolicy):
    """FeederInsert-v0's force-aware trajectory (Cartesian): a guarded descent, then force regulation.

    It reads only the observation (the F/T force through ``observation_layout["wrench"]``, the observed hole top's
    height, the virtual-target offset, the peg's tilt) and leaves every gain slice at the env's fixed gains (clipped
    to the bounds), so a gain schedule can overwrite them. It never moves the target laterally before the first
    contact (a lateral move makes the heavy, stiff phase lag its target by ``B* v / K*``, far beyond the 60 µm
    tolerance); the chamfer and a compliant arm align the peg.

    1. Descend: the target goes down ``approach_rate`` per step until ``slow_height`` above the observed hole top,
       then ``contact_rate`` per step.
    2. Guard: once the observed force exceeds ``contact_threshold`` (above the tool vibration's 8 N), the target
       holds for ``settle_steps`` steps.
    3. Regulate: the target moves down by ``admittance * (force_setpoint - F_push)`` per step (F_push the observed
       force pushing up on the peg, N), within ``press_rate`` per step, and never below ``goal_depth`` under the
       observed top; laterally by ``lateral_admittance`` times the observed lateral force (toward relieving it).

    Args:
        env: the (possibly wrapped) FeederInsert env, Cartesian space.
        approach_rate, contact_rate, press_rate: m per step.
        slow_height: m above the observed hole top.
        contact_threshold: N of observed force that ends the guarded descent.
        settle_steps: steps held at the first contact.
        force_setpoint: N of pushing force the regulation aims at.
        admittance: m per N per step (vertical).
        lateral_admittance: m per N per step (0: no lateral regulation).
        goal_depth: m below the observed hole top, the deepest target.
    """

    SEARCH_SPACE: ClassVar[Mapping[str, tuple]] = MappingProxyType({
        "approach_rate": (0.001, 0.005),
        "slow_height": (0.002, 0.02),
        "contact_rate": (0.0002, 0.003, "log"),
        "contact_threshold": (12.0, 30.0),
        "settle_steps": (0, 6),
        "force_setpoint": (5.0, 50.0),
        "admittance": (1e-5, 1e-3, "log"),
        "press_rate": (0.0005, 0.005, "log"),
        "lateral_admittance": (0.0, 2e-5),
    })  # fmt: skip
    """Each parameter's search range, ``(low, high)`` or ``(low, high, "log")`` (the force-aware trajectory
    interface of issue 27)."""

    def __init__(self, env: gym.Env, approach_rate: float = 0.003, slow_height: float = 0.006,
                 contact_rate: float = 0.001, contact_threshold: float = 14.0, settle_steps: int = 2,
                 force_setpoint: float = 30.0, admittance: float = 2e-4, press_rate: float = 0.002,
                 lateral_admittance: float = 0.0, goal_depth: float = SUCCESS_DEPTH + 0.006) -> None:  # fmt: skip
        base = env.unwrapped
        if base.space_name != "cartesian":
            raise ValueError("FeederGuardedInsert needs space='cartesian'")
        super().__init__(env)
        layout = base.observation_layout
        self.offset_slice, self.task_slice, self.wrench_slice = (
            layout["target_offset"],
            layout["task"],
            layout["wrench"],
        )
        self.task_entries = base.task_observation_layout.slices()
        self.scale_p, self.scale_r = base.trajectory_scale
        self.approach_rate, self.slow_height, self.contact_rate = approach_rate, slow_height, contact_rate
        self.contact_threshold, self.settle_steps = contact_threshold, int(np.rint(settle_steps))
        self.force_setpoint, self.admittance, self.press_rate = force_setpoint, admittance, press_rate
        self.lateral_admittance, self.goal_depth = lateral_admittance, goal_depth
        self.fixed_action = self.layout.encode()  # the env's fixed gains (clipped to the bounds), zero trajectory
        self.reset()

    def reset(self) -> None:
        """Start a new episode (the descent)."""
        self.contact_step: int | None = None
        self.steps = 0

    def action(self, obs: np.ndarray) -> np.ndarray:
        task, entries = np.asarray(obs[self.task_slice], dtype=float), self.task_entries
        height = -task[entries["depth"]][0] * HOLE_DEPTH  # tip above the observed hole top, m (negative: inside)
        (axis_x, axis_y), (yaw_error,) = task[entries["tilt"]], task[entries["yaw"]]
        offset = np.asarray(obs[self.offset_slice], dtype=float)
        force = np.asarray(obs[self.wrench_slice][:3], dtype=float) * WRENCH_SCALE[:3]  # robot on the world, N
        self.steps += 1
        if self.contact_step is None and float(np.linalg.norm(force)) > self.contact_threshold:
            self.contact_step = self.steps
        move = np.zeros(3)
        deepest = height + self.goal_depth  # how far the tip may still go down, m
        if self.contact_step is None:
            rate = self.approach_rate if height > self.slow_height else self.contact_rate
            move[2] = -min(rate, max(0.0, deepest + offset[2]))
        elif self.steps - self.contact_step >= self.settle_steps:
            push = -force[2]  # the robot pushes down (-z) on the part
            down = float(np.clip(self.admittance * (self.force_setpoint - push), -self.press_rate, self.press_rate))
            move[2] = -min(down, max(0.0, deepest + offset[2])) if down > 0 else -down
            move[:2] = -self.lateral_admittance * force[:2]  # give way to the lateral force
        turn = np.array([-axis_y, axis_x, -yaw_error]) - offset[3:]
        action = self.fixed_action.copy()
        action[:3] = np.clip(move / self.scale_p, -1.0, 1.0)
        action[3:6] = np.clip(turn / self.scale_r, -1.0, 1.0)
        return action


def scripted_policy(env: gym.Env, **kwargs: Any) -> ScriptedPolicy:
    """The scripted baseline that ``env``'s task card names, built on ``env`` (``kwargs`` go to its class).

    Raises:
        NoScriptedPolicyError: ``"no scripted policy for 'x'; registered: [...]"``.
    """
    env_id = env.spec.id if env.spec is not None else None
    card = find_card(env_id)
    if card is None or card.scripted_policy is None:
        registered = sorted(card.id for card in task_cards() if card.scripted_policy is not None)
        raise NoScriptedPolicyError(f"no scripted policy for {env_id!r}; registered: {registered}")
    module, _, name = card.scripted_policy.partition(":")
    return getattr(importlib.import_module(module), name)(env, **kwargs)
