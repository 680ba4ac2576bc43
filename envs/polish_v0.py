"""SPEC_PLACEHOLDER"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import mujoco
import numpy as np

from ..control.exceptions import InvalidTaskArgumentError
from .scenes.polish import SHAKER_JOINT, ImpedancePolishScene, shaker_state, shaker_stiffness
from .task_terms import in_range, interval, non_negative, positive, reward_weights
from .wipe_v0 import CONTACT_THRESHOLD
from .wipe_v1 import WipeV1Env

TOUCH_THRESHOLD = 0.5
"""N: a true contact force on the tool above this is the first touch, which stops the spindle."""


def spindle_force(amplitude: float, phase: float, freq: float, ramp: float, time: float) -> np.ndarray:
    """The spindle's imbalance force (N, world frame, (3,)) at ``time`` (s) since the episode began: a vector of
    magnitude ``A`` turning in the x-z plane, ``A (cos(w t + phi), 0, sin(w t + phi))`` (the spindle's axis along
    y), faded in by a raised cosine over ``ramp`` s (exactly 1 from then on)."""
    envelope = 0.5 - 0.5 * math.cos(math.pi * min(time, ramp) / ramp)
    angle = 2.0 * math.pi * freq * time + phase
    return envelope * amplitude * np.array([math.cos(angle), 0.0, math.sin(angle)])


class PolishV0Env(WipeV1Env):
    """Polish along a trail on a vibrating workpiece after a transfer with a vibrating spindle (module docstring)."""

    robosuite_task = ImpedancePolishScene.__name__
    default_armature_scale: ClassVar[float] = 0.0
    reset_options: ClassVar[frozenset[str]] = frozenset({"spindle_amplitude", "vibration_amplitude"})

    def _configure_task(
        self,
        spindle_amplitude: tuple[float, float] = (8.0, 12.0),
        spindle_freq: float = 20.0,
        spindle_ramp: float = 0.3,
        vibration_amplitude: tuple[float, float] = (5e-5, 7e-5),
        vibration_freq: float = 25.0,
        tracking_tolerance: float = 6e-5,
        tracking_penalty: float = 1.0,
        band_grace: int = 10,
        table_height_range: tuple[float, float] = (-0.01, 0.01),
        force_band: tuple[float, float] = (5.0, 15.0),
        force_limit: float = 70.0,
        success_fraction: float = 0.5,
        in_band_fraction: float = 0.8,
        **weights: float,
    ) -> None:
        super()._configure_task(
            table_height_range=table_height_range,
            force_band=force_band,
            force_limit=force_limit,
            success_fraction=success_fraction,
            in_band_fraction=in_band_fraction,
            **weights,
        )
        self.spindle_range = interval("spindle_amplitude", spindle_amplitude, within=(0.0, 50.0))
        self.spindle_freq = in_range("spindle_freq", spindle_freq, 1.0, 100.0)
        self.spindle_ramp = positive("spindle_ramp", spindle_ramp)
        self.vibration_range = interval("vibration_amplitude", vibration_amplitude, within=(0.0, 0.002))
        self.vibration_freq = in_range("vibration_freq", vibration_freq, 1.0, 100.0)
        self.tracking_tolerance = positive("tracking_tolerance", tracking_tolerance)
        if isinstance(band_grace, bool) or not isinstance(band_grace, (int, np.integer)) or band_grace < 0:
            raise InvalidTaskArgumentError(f"band_grace must be a non-negative integer, got {band_grace!r}")
        self.band_grace = int(band_grace)
        self.weights.update(reward_weights(tracking=("tracking_penalty", tracking_penalty)))
        self.spindle_amplitude = self.vibration_amplitude = 0.0
        self.spindle_phase = self.vibration_phase = 0.0

    def _setup_scene(self) -> None:
        super()._setup_scene()
        m = self.model
        joint = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, SHAKER_JOINT)
        self._shaker_qpos = int(m.jnt_qposadr[joint])
        self._shaker_dof = int(m.jnt_dofadr[joint])
        m.jnt_stiffness[joint] = shaker_stiffness(self.vibration_freq, float(m.opt.timestep))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        options = dict(options or {})
        unknown = set(options) - self.reset_options
        if unknown:
            raise InvalidTaskArgumentError(f"unknown reset options {sorted(unknown)}; accepted: {sorted(self.reset_options)}")
        self._pins = options
        return super().reset(seed=seed, options=None)

    def _reset_task(self) -> None:
        super()._reset_task()  # the table height and the trail first: a seed gives Wipe-v1's draws
        rng, pins = self.np_random, getattr(self, "_pins", {})
        self.spindle_amplitude = float(rng.uniform(*self.spindle_range))
        self.spindle_phase = float(rng.uniform(0.0, 2.0 * np.pi))
        self.vibration_amplitude = float(rng.uniform(*self.vibration_range))
        self.vibration_phase = float(rng.uniform(0.0, 2.0 * np.pi))
        if "spindle_amplitude" in pins:
            self.spindle_amplitude = non_negative("spindle_amplitude", pins["spindle_amplitude"])
        if "vibration_amplitude" in pins:
            self.vibration_amplitude = in_range("vibration_amplitude", pins["vibration_amplitude"], 0.0, 0.002)
        d = self.data
        qpos, qvel = shaker_state(
            self.vibration_amplitude, self.vibration_freq, self.vibration_phase, float(d.time), self.model.opt.timestep
        )
        d.qpos[self._shaker_qpos], d.qvel[self._shaker_dof] = qpos, qvel
        self._touched = False
        self._step_errors: list[np.ndarray] = []
        self._tracking_error_step = 0.0
        self._tracking_error_max = 0.0
        self._tracking_violated = False

    def _start_episode(self) -> None:
        super()._start_episode()
        self._spindle_start = float(self.data.time)
        self._spindle_on = True  # also at A = 0: the profile checks the tracking at every physics step
        self.arm.set_external_wrench_profile(self._spindle)

    # -- the spindle, at every physics step --------------------------------------------------------
    def _spindle(self, time: float) -> np.ndarray:
        """The applied wrench of this physics step; also checks the tracking and the first touch (the state is
        this physics step's, after ``mj_step1``)."""
        arm = self.arm
        wrench = np.zeros(6)
        if self._touched:
            return wrench
        applied = arm.external_wrench[:3] if arm.external_wrench is not None else 0.0
        if np.linalg.norm(arm._tool_external_force() - applied) > TOUCH_THRESHOLD:  # cfrc_ext: the last step's
            self._touched = True
            return wrench
        target = arm.segment.sample(arm.substep * arm.dt).position
        self._step_errors.append(target - self.data.site_xpos[arm.site_id])
        wrench[:3] = spindle_force(
            self.spindle_amplitude, self.spindle_phase, self.spindle_freq, self.spindle_ramp, time - self._spindle_start
        )
        return wrench

    def _reward_terms(self) -> dict[str, float]:
        if self._spindle_on and self._touched:  # the spindle stopped: the compiled law resumes
            self.arm.set_external_wrench(None)
            self._spindle_on = False
        terms = super(WipeV1Env, self)._reward_terms()  # Wipe-v0's terms; the in-band count is this class's
        normal, _ = self._forces()
        if self._contact_steps or normal > CONTACT_THRESHOLD:
            self._contact_steps += 1
            if self._contact_steps > self.band_grace:  # the landing settles first
                self._band_steps += int(self._band_error(normal) == 0.0)
        if self._step_errors:  # the vibration: the error about its mean over the step (the lag varies slower)
            errors = np.array(self._step_errors)
            self._tracking_error_step = float(np.max(np.linalg.norm(errors - errors.mean(axis=0), axis=1)))
            self._step_errors = []
        violated = self._tracking_error_step > self.tracking_tolerance
        self._tracking_error_max = max(self._tracking_error_max, self._tracking_error_step)
        self._tracking_error_step = 0.0
        self._tracking_violated = self._tracking_violated or violated
        terms["tracking"] = -self.weights["tracking"] if violated else 0.0
        return terms

    @property
    def band_fraction(self) -> float:
        """Fraction of the steps from ``band_grace`` steps after the first contact that were in band (0 before)."""
        counted = self._contact_steps - self.band_grace
        return self._band_steps / counted if counted > 0 else 0.0

    def worst_step_reward(self) -> float:
        """Wipe's, and the ``tracking`` penalty."""
        return super().worst_step_reward() - self.weights["tracking"]

    def _band_error(self, normal: float) -> float:  # reward term and in-band count: the step's mean and peak
        low, high = self.force_band
        arm = self.arm
        mean, peak = arm.mean_contact_force, arm.peak_contact_force
        return max(0.0, low - mean) + max(0.0, peak - high)

    def _is_success(self) -> bool:
        return super()._is_success() and not self._tracking_violated

    def _task_info(self) -> dict[str, Any]:
        return {
            **super()._task_info(),
            "spindle_amplitude": self.spindle_amplitude,
            "vibration_amplitude": self.vibration_amplitude,
            "touched": self._touched,
            "tracking_error_max": self._tracking_error_max,
            "tracking_violated": self._tracking_violated,
            "step_mean_force": self.arm.mean_contact_force,
            "step_peak_force": self.arm.peak_contact_force,
        }
