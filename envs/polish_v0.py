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
from .wipe_v1 import WipeV1Env

TOUCH_THRESHOLD = 0.5
"""N: a true contact force on the tool above this is the first touch, which stops the spindle."""


def spindle_force(amplitude: float, phase: float, freq: float, ramp: float, time: float) -> float:
    """The spindle's axial vibration force (N, along world z, the tool's normal) at ``time`` (s) since the episode
    began: ``A sin(w t + phi)``, faded in by a raised cosine over ``ramp`` s (exactly 1 from then on)."""
    envelope = 0.5 - 0.5 * math.cos(math.pi * min(time, ramp) / ramp)
    return envelope * amplitude * math.sin(2.0 * math.pi * freq * time + phase)


def lock_in(times: np.ndarray, values: np.ndarray, freq: float) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares fit of ``c + d t + a cos(w t) + b sin(w t)`` to ``values`` (n,) or (n, k) at ``times`` (n,)
    (s): returns ``(c, (a, b))``, the offset (k,) and the (2, k) quadrature amplitudes at ``freq`` (Hz). The
    offset and the trend take what varies slower; over whole periods of ``freq`` and of the 20 Hz policy rate
    (4 steps at 25 Hz: 5 and 4 periods), the policy rate's harmonics (the virtual trajectory's per-step pattern)
    do not enter ``(a, b)``."""
    t = times - times[0]
    omega = 2.0 * math.pi * freq
    basis = np.column_stack((np.ones_like(t), t, np.cos(omega * t), np.sin(omega * t)))
    coef, *_ = np.linalg.lstsq(basis, values, rcond=None)
    return coef[0], coef[2:4]


def vibration_amplitude(samples: np.ndarray, freq: float) -> float:
    """The tool's vibration at the spindle frequency in a window of tracking errors: ``samples`` (n, 4) rows
    ``(t (s), e_x, e_y, e_z (m))``, ``e = x* - x``: the semi-major axis (m) of the ellipse :func:`lock_in` fits
    at ``freq`` (its largest excursion; ``|e_z|``'s amplitude for the axial spindle)."""
    _, quadrature = lock_in(samples[:, 0], samples[:, 1:], freq)
    return float(np.linalg.svd(quadrature.T, compute_uv=False)[0])


M_RATIO_BOUNDS = (0.5, 4.0)
"""Polish-v0's default ``gain_bounds["M"]`` (ratios to diag Lambda): the arm default's 4 at the top, and 0.5 at
the bottom, below the suite's 0.75, so that the lightest action reaches the inertia floor (0.6 Lambda, raised
where Lambda is coupled): in contact the lightest M* is what the ripple asks for."""


class PolishV0Env(WipeV1Env):
    """Polish along a trail on a vibrating workpiece after a transfer with a vibrating spindle (module docstring)."""

    def __init__(self, *args: Any, gain_bounds: Mapping[str, Any] | None = None, **kwargs: Any) -> None:
        super().__init__(*args, gain_bounds={"M": M_RATIO_BOUNDS, **dict(gain_bounds or {})}, **kwargs)

    robosuite_task = ImpedancePolishScene.__name__
    default_armature_scale: ClassVar[float] = 0.0
    reset_options: ClassVar[frozenset[str]] = frozenset({"spindle_amplitude", "vibration_amplitude"})

    def _configure_task(
        self,
        spindle_amplitude: tuple[float, float] = (10.0, 11.0),
        spindle_freq: float = 25.0,
        spindle_ramp: float = 0.3,
        vibration_amplitude: tuple[float, float] = (2.0e-5, 2.1e-5),
        vibration_freq: float = 25.0,
        tracking_tolerance: float = 3.0e-5,
        tracking_penalty: float = 1.0,
        ripple_tolerance: float = 6.6,
        ripple_penalty: float = 1.0,
        tracking_window: int = 4,
        band_grace: int = 20,
        table_height_range: tuple[float, float] = (-0.005, 0.005),
        force_band: tuple[float, float] = (5.0, 15.0),
        force_limit: float = 200.0,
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
        if isinstance(tracking_window, bool) or not isinstance(tracking_window, (int, np.integer)) or tracking_window < 1:
            raise InvalidTaskArgumentError(f"tracking_window must be a positive integer, got {tracking_window!r}")
        self.tracking_window = int(tracking_window)
        if isinstance(band_grace, bool) or not isinstance(band_grace, (int, np.integer)) or band_grace < 0:
            raise InvalidTaskArgumentError(f"band_grace must be a non-negative integer, got {band_grace!r}")
        self.band_grace = int(band_grace)
        self.ripple_tolerance = positive("ripple_tolerance", ripple_tolerance)
        self.weights.update(
            reward_weights(tracking=("tracking_penalty", tracking_penalty), ripple=("ripple_penalty", ripple_penalty))
        )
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
        self._forces_window: list[tuple[float, float]] = []
        self._windows = self._band_windows = 0
        self.ripple_max = 0.0
        self.ripples: list[float] = []  # per judged window, N
        self.window_means: list[float] = []

    def _start_episode(self) -> None:
        super()._start_episode()
        self._window_samples = self.tracking_window * round(1.0 / (self.control_freq * self.model.opt.timestep))
        self._spindle_start = float(self.data.time)
        # also at A = 0: the profile checks the tracking, then records the contact force, at every physics step
        self.arm.set_external_wrench_profile(self._spindle)

    # -- the spindle, at every physics step --------------------------------------------------------
    def _spindle(self, time: float) -> np.ndarray:
        """The applied wrench of this physics step; also checks the tracking and the first touch (the state is
        this physics step's, after ``mj_step1``)."""
        arm = self.arm
        wrench = np.zeros(6)
        applied = arm.external_wrench[:3] if arm.external_wrench is not None else 0.0
        contact = arm._tool_external_force() - applied  # cfrc_ext: the last physics step's, less the spindle
        if self._touched:
            self._forces_window.append((time, float(contact[2])))  # the part's push on the tool: F_n
            return wrench
        if np.linalg.norm(contact) > TOUCH_THRESHOLD:
            self._touched = True
            return wrench
        target = arm.segment.sample(arm.substep * arm.dt).position
        self._step_errors.append((time, *(target - self.data.site_xpos[arm.site_id])))
        wrench[2] = spindle_force(
            self.spindle_amplitude, self.spindle_phase, self.spindle_freq, self.spindle_ramp, time - self._spindle_start
        )
        return wrench

    def _reward_terms(self) -> dict[str, float]:
        terms = super(WipeV1Env, self)._reward_terms()  # Wipe-v0's terms; the in-band count is this class's
        terms["ripple"] = 0.0
        if self._touched:
            self._contact_steps += 1
            if self._contact_steps <= self.band_grace:  # the landing settles first
                self._forces_window = []
            elif len(self._forces_window) >= self._window_samples:
                samples = np.array(self._forces_window)
                self._forces_window = []
                mean, quadrature = lock_in(samples[:, 0], samples[:, 1], self.vibration_freq)
                ripple = float(np.hypot(*quadrature))
                low, high = self.force_band
                self.ripple_max = max(self.ripple_max, ripple)
                self.ripples.append(ripple)
                self.window_means.append(float(mean))
                self._windows += 1
                rippled = ripple > self.ripple_tolerance
                self._band_windows += int(not rippled and low <= float(mean) <= high)
                terms["ripple"] = -self.weights["ripple"] if rippled else 0.0
        if self._touched:
            self._step_errors = []  # a window the touch cut short is not judged
        elif len(self._step_errors) >= self._window_samples:
            self._tracking_error_step = vibration_amplitude(np.array(self._step_errors), self.spindle_freq)
            self._step_errors = []
        violated = self._tracking_error_step > self.tracking_tolerance
        self._tracking_error_max = max(self._tracking_error_max, self._tracking_error_step)
        self._tracking_error_step = 0.0
        self._tracking_violated = self._tracking_violated or violated
        terms["tracking"] = -self.weights["tracking"] if violated else 0.0
        return terms

    @property
    def band_fraction(self) -> float:
        """Fraction of the judged windows in band: mean normal force in the band and ripple within tolerance
        (0 before the first judged window)."""
        return self._band_windows / self._windows if self._windows else 0.0

    def worst_step_reward(self) -> float:
        """Wipe's, and the ``tracking`` penalty."""
        return super().worst_step_reward() - self.weights["tracking"] - self.weights["ripple"]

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
            "ripple_max": self.ripple_max,
            "band_windows": self._windows,
        }
