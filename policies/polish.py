"""Polish-v0's force-aware scripted trajectory and its hand schedule (:mod:`impedance_gym.envs.polish_v0`).

:class:`PolishForceAware` is the task's scripted baseline *and* its force-aware trajectory (the oracle's
fixed side gets it too, issue 27): a guarded approach, then force regulation through the virtual target. It
leaves the gain slices at the env's fixed gains (a schedule overwrites them). :func:`polish_hand` is the
two-phase schedule of the spec: heavy and damped until the contact, light along the normal after it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

import gymnasium as gym
import numpy as np

from ..control import so3_log
from ..envs.robosuite_env import WRENCH_SCALE
from .schedules import PhaseGains, ScheduleParams
from .scripted import ScriptedPolicy


class PolishForceAware(ScriptedPolicy):
    """Level the tool, transfer at hover height over the trail's nearest marker, descend until the F/T sensor
    reads ``contact_force``, then follow the nearest unwiped marker while the virtual target's height moves
    with the force error (admittance): ``dz* = -admittance (F_ref - F_n) / K*z`` per step, at most 2 mm.

    It reads the observation (the F/T normal force, the nearest marker, the end effector relative to the
    nominal top) and, like the other arm baselines, the virtual target and the flat orientation from the env.
    The approach's lateral speed changes by at most ``max_step_change`` per step: a jerk of the virtual target
    shakes the tool at the policy rate, which the tracking check (about the step's mean) would count.

    Args (each with a default: CMA-ES's start; :attr:`SEARCH_SPACE` gives the searched ranges):
        transfer_speed: largest lateral target move per step in free motion, m.
        hover_height: height above the nominal top of the transfer, m.
        approach_speed: descent per step of the guarded approach, m.
        contact_force: observed normal force that ends the approach, N (above the spindle's force, which the
            sensor also reads in free motion).
        force_ref: the normal force the admittance aims at, N.
        admittance: fraction of the force error's spring offset ``(F_ref - F_n) / K*z`` moved per step.
        polish_speed: largest lateral target move per step in contact, m.
        max_step_change: largest change per step of the target's move in free motion, m.
        turn_rate: largest turn of the target per step, rad.
        height_step_change: in contact, the largest change per step of the target's height move, m: the
            impedance pushes ``M* x*''`` on the part, so a jerky force loop shakes the force by M* times its
            acceleration (with M* = 60 kg, 1 m/s² is 60 N).
    """

    SEARCH_SPACE: ClassVar[Mapping[str, tuple]] = {
        "transfer_speed": (0.002, 0.012),
        "approach_speed": (0.0005, 0.004),
        "contact_force": (12.0, 20.0),
        "force_ref": (7.0, 13.0),
        "admittance": (0.05, 0.6, "log"),
        "polish_speed": (0.002, 0.012),
        "height_step_change": (0.00005, 0.001, "log"),
    }

    def __init__(
        self,
        env: gym.Env,
        transfer_speed: float = 0.006,
        hover_height: float = 0.012,
        approach_speed: float = 0.0005,
        contact_force: float = 12.5,
        force_ref: float = 10.0,
        admittance: float = 0.3,
        polish_speed: float = 0.006,
        max_step_change: float = 0.0005,
        turn_rate: float = 0.005,
        height_step_change: float = 0.0002,
    ) -> None:
        super().__init__(env)
        self.transfer_speed, self.hover_height = float(transfer_speed), float(hover_height)
        self.approach_speed, self.contact_force = float(approach_speed), float(contact_force)
        self.force_ref, self.admittance = float(force_ref), float(admittance)
        self.polish_speed, self.max_step_change = float(polish_speed), float(max_step_change)
        self.turn_rate, self.height_step_change = float(turn_rate), float(height_step_change)
        layout = self.unwrapped.observation_layout
        self._normal_index = layout["wrench"].start + 2  # obs holds wrench / WRENCH_SCALE; F_n = -F_z
        task = self.unwrapped.task_observation_layout
        start = layout["task"].start
        self._offset = slice(start + task["table_offset"].start, start + task["table_offset"].stop)
        self._marker = slice(start + task["nearest_marker"].start, start + task["nearest_marker"].stop)
        self.reset()

    def reset(self) -> None:
        self._landed = self._descending = False
        self._last_step = np.zeros(3)

    def action(self, obs: np.ndarray) -> np.ndarray:
        env = self.unwrapped
        target = env.arm.target
        _, rotation = env._ee_pose()
        action = np.zeros(env.action_space.shape)
        scale_p, scale_r = env.trajectory_scale
        turn = so3_log(env.flat_rotation @ target.rotation.T)
        action[3:6] = np.clip(turn, -self.turn_rate, self.turn_rate) / scale_r  # slow: a fast turn shakes the tip
        normal = -float(obs[self._normal_index]) * WRENCH_SCALE[2]
        self._landed = self._landed or normal > self.contact_force
        marker = np.asarray(obs[self._marker], dtype=np.float64)  # nearest unwiped marker minus the tool, m
        # the target's height above the nominal top: the tool's observed height plus the target's offset
        height = float(obs[self._offset][2]) + (target.position[2] - env._ee_pose()[0][2])
        step = np.zeros(3)
        speed = self.polish_speed if self._landed else self.transfer_speed
        step[:2] = np.clip(marker[:2] + (env._ee_pose()[0][:2] - target.position[:2]), -speed, speed)
        if self._landed:
            stiffness = float(env.gains_in_force()["K"][2])
            step[2] = np.clip(-self.admittance * (self.force_ref - normal) / stiffness, -0.001, 0.001)
        else:
            level = -rotation[2, 2] > np.cos(np.radians(1.5))
            over = np.linalg.norm(marker[:2]) < 0.01
            self._descending = self._descending or (level and over and height < self.hover_height + 0.001)
            if self._descending:  # the guarded approach: on down until the sensor reads the contact
                step[2] = -self.approach_speed
            else:
                step[2] = np.clip(self.hover_height - height, -self.transfer_speed, self.transfer_speed)
        change = np.clip(step - self._last_step, -self.max_step_change, self.max_step_change)
        if self._landed:  # in contact M* (x* - x)'' pushes on the part: the height's speed changes slowly
            change[2] = np.clip(step[2] - self._last_step[2], -self.height_step_change, self.height_step_change)
        elif self._descending:  # the approach's constant speed
            change[2] = step[2] - self._last_step[2]
        step = self._last_step = self._last_step + change
        action[:3] = np.clip(step / scale_p, -1, 1)
        return action


def polish_hand(env: gym.Env) -> ScheduleParams:
    """Polish-v0 (``gains="variable_full"``): heavy and damped on every translational axis until the observed
    force first exceeds 12.5 N (above the spindle's 10-11 N, which the sensor reads in free motion): M* ratio 4,
    zeta 2, so the spindle's vibration stays within the tolerance. Then light along the normal: M* ratio 0.5 (the
    inertia floor), zeta 1, so the workpiece's vibration passes with the smallest ripple; still heavy in the
    tangent plane. K* 1500 / 1500 / 2000 N/m throughout (at 25 Hz K* does not matter; 2000 N/m along z makes the
    guarded approach build its force fast). M* values are ratios to diag Lambda (the env's ``gain_bounds["M"]``);
    no force loop (the trajectory regulates the force)."""
    heavy = PhaseGains(
        K={"lateral": 1500.0, "vertical": 2000.0},
        damping_ratio={"lateral": 2.0, "vertical": 2.0},
        M={"lateral": 4.0, "vertical": 4.0},
    )
    light = PhaseGains(
        K={"lateral": 1500.0, "vertical": 2000.0},
        damping_ratio={"lateral": 2.0, "vertical": 1.0},
        M={"lateral": 4.0, "vertical": 0.5},
    )
    return ScheduleParams(free=heavy, contact=light, contact_threshold=12.5)
