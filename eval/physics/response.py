"""Step responses of the closed loop and their fit to a mass-spring-damper.

Used by the closed-loop tests and the step-response demo: push the arm with a
known wrench, record the end effector at every physics step, and identify the
natural frequency, damping ratio and static deflection.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
from scipy.optimize import curve_fit

from ...envs.impedance_arm import ImpedanceArm


@dataclasses.dataclass(frozen=True)
class StepResponse:
    """Recorded response to a wrench step applied at t = 0.

    Attributes:
        time: shape (T,), s, after each physics step.
        ee_position: shape (T, 3), m, end-effector position minus its position at t = 0.
        joint_position: shape (T, n), rad, joint angles minus those at t = 0.
        wrench_feedback: shape (T, 6), the fed-back wrench at each step, [N; N·m].
    """

    time: np.ndarray
    ee_position: np.ndarray
    joint_position: np.ndarray
    wrench_feedback: np.ndarray


def hold_other_actuators(arm: ImpedanceArm) -> None:
    """Point every actuator that is not the arm's (the gripper's position servos) at its current length,
    so the fingers stay still while the arm is stepped without robosuite's gripper controller."""
    model, data = arm.model, arm.data
    mujoco.mj_forward(model, data)
    others = np.setdiff1d(np.arange(model.nu), arm.actuator_ids)
    low, high = model.actuator_ctrlrange[others].T
    data.ctrl[others] = np.clip(data.actuator_length[others], low, high)


def physics_step(arm: ImpedanceArm) -> None:
    """One physics step as robosuite's ``lite_physics`` loop takes it: ``mj_step1``, the law, ``mj_step2``."""
    mujoco.mj_step1(arm.model, arm.data)
    arm.data.ctrl[arm.actuator_ids] = arm.compute_torque()
    mujoco.mj_step2(arm.model, arm.data)


def record_step_response(arm: ImpedanceArm, wrench: np.ndarray, seconds: float) -> StepResponse:
    """Apply ``wrench`` (6,) at the end effector from rest and record ``seconds`` of motion.

    Steps MuJoCo with :func:`physics_step`, without robosuite's bookkeeping;
    the gripper holds its current opening.
    """
    data = arm.data
    steps = round(seconds / arm.dt)
    hold_other_actuators(arm)
    start_ee = data.site_xpos[arm.site_id].copy()
    start_q = data.qpos[arm.qpos_ids].copy()
    arm.set_external_wrench(wrench)
    ee = np.empty((steps, 3))
    joints = np.empty((steps, arm.n))
    feedback = np.empty((steps, 6))
    for i in range(steps):
        physics_step(arm)
        ee[i] = data.site_xpos[arm.site_id]  # site_xpos is from step1 of this step, so lags qpos by dt
        joints[i] = data.qpos[arm.qpos_ids]
        feedback[i] = arm.wrench_feedback
    time = arm.dt * np.arange(steps)
    return StepResponse(time, ee - start_ee, joints - start_q, feedback)


@dataclasses.dataclass(frozen=True)
class SecondOrderFit:
    """Parameters of ``x'' + 2 zeta wn x' + wn² x = wn² x_ss`` fitted to a step response from rest.

    Attributes:
        natural_frequency: wn, rad/s.
        damping_ratio: zeta.
        steady_state: x_ss, the static response, units of the signal.
        delay: dead time before the response starts, s.
        rms_residual: root-mean-square fit error, units of the signal.
    """

    natural_frequency: float
    damping_ratio: float
    steady_state: float
    delay: float
    rms_residual: float


def second_order_step(t: np.ndarray, wn: float, zeta: float, x_ss: float, delay: float = 0.0) -> np.ndarray:
    """Analytic unit-initial-rest step response of a second-order system (any zeta > 0)."""
    tau = np.clip(t - delay, 0.0, None)
    if zeta < 1.0:
        wd = wn * np.sqrt(1.0 - zeta**2)
        envelope = np.exp(-zeta * wn * tau)
        return x_ss * (1.0 - envelope * (np.cos(wd * tau) + zeta / np.sqrt(1.0 - zeta**2) * np.sin(wd * tau)))
    if zeta == 1.0:
        return x_ss * (1.0 - np.exp(-wn * tau) * (1.0 + wn * tau))
    root = np.sqrt(zeta**2 - 1.0)
    s1, s2 = -wn * (zeta - root), -wn * (zeta + root)
    return x_ss * (1.0 + (s2 * np.exp(s1 * tau) - s1 * np.exp(s2 * tau)) / (s1 - s2))


def fit_second_order(time: np.ndarray, signal: np.ndarray, guess_frequency: float) -> SecondOrderFit:
    """Least-squares fit of :func:`second_order_step` to ``signal`` (T,) sampled at ``time`` (T,).

    Args:
        guess_frequency: starting wn, rad/s (the designed one is a good guess).
    """
    x_ss_guess = float(np.mean(signal[-max(1, len(signal) // 10) :]))
    # Fit with zeta < 1 and >= 1 branches separately; keep the better one.
    best = None
    for zeta0 in (0.3, 0.7, 1.5):
        try:
            params, _ = curve_fit(
                second_order_step,
                time,
                signal,
                p0=(guess_frequency, zeta0, x_ss_guess, 0.0),
                bounds=([1e-3, 1e-3, -np.inf, 0.0], [1e4, 20.0, np.inf, 0.05]),
                maxfev=20_000,
            )
        except RuntimeError:
            continue
        residual = float(np.sqrt(np.mean((second_order_step(time, *params) - signal) ** 2)))
        if best is None or residual < best[1]:
            best = (params, residual)
    if best is None:
        raise RuntimeError("second-order fit did not converge")
    (wn, zeta, x_ss, delay), residual = best
    return SecondOrderFit(float(wn), float(zeta), float(x_ss), float(delay), residual)
