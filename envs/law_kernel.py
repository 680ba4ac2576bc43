"""The Cartesian law of :func:`impedance_gym.control.cartesian_impedance_torque`, compiled (numba).

The pure law in :mod:`impedance_gym.control.law` is the reference: it is what the tests derive and
what every caller outside the 500 Hz loop uses. At each physics step the same arithmetic spends most
of its time in the Python overhead of some forty small numpy calls, so
:class:`~impedance_gym.envs.impedance_arm.ImpedanceArm` runs this fused copy instead, on every
physics step, the first of each policy step included (there the law's input shapes are checked first).
``tests/test_law_kernel.py`` holds the two to rounding error on random problems.

The only difference is the linear algebra: Cholesky factorisations of M and ``J inv(M) J^T``
instead of LU. Whenever a factorisation fails (M or ``J inv(M) J^T`` not numerically positive
definite: near a singularity, where the reference falls back to a pseudo-inverse) or the torque is
not finite, the kernel reports it and the caller runs the reference law, which handles those cases
(or names the non-finite input).
"""

from __future__ import annotations

import math

import numba
import numpy as np

OK, FACTORISATION_FAILED, NOT_FINITE = 0, 1, 2
"""Kernel status codes."""

_SMALL_ANGLE = 1e-7  # as impedance_gym.control.so3


@numba.njit(cache=True, inline="always")
def _so3_log(r, out):
    """:func:`impedance_gym.control.so3.so3_log` of ``r`` (3, 3) into ``out`` (3,), same branches."""
    a0, a1, a2 = r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]  # 2 sin(angle) axis
    cos_angle = min(max((r[0, 0] + r[1, 1] + r[2, 2] - 1.0) * 0.5, -1.0), 1.0)
    sin_angle = 0.5 * math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    angle = math.atan2(sin_angle, cos_angle)
    if angle < _SMALL_ANGLE or sin_angle > 1e-4:
        scale = 0.5 if angle < _SMALL_ANGLE else angle / (2.0 * sin_angle)
        out[0], out[1], out[2] = a0 * scale, a1 * scale, a2 * scale
        return
    # Near pi: the axis from the symmetric part, (R + R^T)/2 = cos I + (1 - cos) a a^T.
    best, column = -np.inf, 0
    for i in range(3):
        value = r[i, i] - cos_angle
        if value > best:
            best, column = value, i
    axis = np.empty(3)
    for i in range(3):
        axis[i] = 0.5 * (r[i, column] + r[column, i]) - (cos_angle if i == column else 0.0)
    norm = math.sqrt(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2)
    sign = 1.0 if axis[0] * a0 + axis[1] * a1 + axis[2] * a2 >= 0.0 else -1.0
    for i in range(3):
        out[i] = sign * axis[i] / norm * angle


@numba.njit(cache=True, inline="always")
def _cholesky(a, low):
    """Lower Cholesky factor of SPD ``a`` (d, d) into ``low``; False if a pivot is not positive."""
    d = a.shape[0]
    for j in range(d):
        s = a[j, j]
        for k in range(j):
            s -= low[j, k] * low[j, k]
        if not s > 0.0:  # also catches NaN
            return False
        pivot = math.sqrt(s)
        low[j, j] = pivot
        for i in range(j + 1, d):
            s = a[i, j]
            for k in range(j):
                s -= low[i, k] * low[j, k]
            low[i, j] = s / pivot
        for i in range(j):
            low[i, j] = 0.0
    return True


@numba.njit(cache=True, inline="always")
def _cholesky_solve(low, b):
    """Solve ``L L^T x = b`` in place (b: (d,))."""
    d = low.shape[0]
    for i in range(d):
        s = b[i]
        for k in range(i):
            s -= low[i, k] * b[k]
        b[i] = s / low[i, i]
    for i in range(d - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, d):
            s -= low[k, i] * b[k]
        b[i] = s / low[i, i]


@numba.njit(cache=True, inline="always")
def _hermite_weights(elapsed, duration, w):
    """:func:`impedance_gym.control.trajectory.hermite_weights` into ``w`` (3, 4)."""
    if elapsed > duration * (1.0 + 1e-9):  # past the end: hold the goal at rest
        for i in range(3):
            for j in range(4):
                w[i, j] = 0.0
        w[0, 2] = 1.0
        return
    T = duration
    u = min(max(elapsed / T, 0.0), 1.0)
    u2, u3 = u * u, u * u * u
    w[0, 0], w[0, 1], w[0, 2], w[0, 3] = 2 * u3 - 3 * u2 + 1, (u3 - 2 * u2 + u) * T, 3 * u2 - 2 * u3, (u3 - u2) * T
    w[1, 0], w[1, 1], w[1, 2], w[1, 3] = (6 * u2 - 6 * u) / T, 3 * u2 - 4 * u + 1, (6 * u - 6 * u2) / T, 3 * u2 - 2 * u
    w[2, 0], w[2, 1], w[2, 2], w[2, 3] = (12 * u - 6) / T**2, (6 * u - 4) / T, (6 - 12 * u) / T**2, (6 * u - 2) / T


@numba.njit(cache=True)
def cartesian_torque(
    q, qd, mass, bias, friction, jacobian, jacobian_dot_qd, position, rotation,
    sample_knots, start_rotation, skew_start, skew2_start, duration, elapsed,
    stiffness, damping, inertia_inv, wrench, posture_position, posture_stiffness, posture_damping,
    torque_low, torque_high, tau, tau_clipped,
):  # fmt: skip
    """The law of :func:`~impedance_gym.control.cartesian_impedance_torque` with a posture, its target
    sampled from a :class:`~impedance_gym.control.trajectory.CartesianSegment`, then clipped.

    Arguments are those of the reference, unpacked: joint state (n,); M (n, n), bias and friction
    (n,); J (6, n), Jd qd (6,), the pose (3,), (3, 3); the segment's ``sample_knots`` (4, 7),
    ``start_rotation``, ``skew_start``, ``skew2_start`` (3, 3), ``duration`` and the time ``elapsed``
    into it (s); K*, B*, inv(M*) (6, 6); the wrench feedback (6,); the posture's q0, kp, kd (n,); the
    torque range (n,), (n,). Writes the law's torque into ``tau`` and its clipped value into
    ``tau_clipped`` (n,). Returns ``(status, clipped)``: a status code (OK, FACTORISATION_FAILED,
    NOT_FINITE; the torques are only meaningful with OK) and whether any torque was clipped.
    """
    # The target: [p*, angle axis, angle] and its two derivatives, then R* = R0 + sin [a]x R0 + (1 - cos) [a]x^2 R0.
    weights = np.empty((3, 4))
    _hermite_weights(elapsed, duration, weights)
    samples = np.empty((3, 7))
    for i in range(3):
        for j in range(7):
            samples[i, j] = (
                weights[i, 0] * sample_knots[0, j]
                + weights[i, 1] * sample_knots[1, j]
                + weights[i, 2] * sample_knots[2, j]
                + weights[i, 3] * sample_knots[3, j]
            )
    target_position, target_twist, target_acceleration = samples[0, :3], samples[1, :6], samples[2, :6]
    sin, versine = math.sin(samples[0, 6]), 1.0 - math.cos(samples[0, 6])
    target_rotation = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            target_rotation[i, j] = start_rotation[i, j] + sin * skew_start[i, j] + versine * skew2_start[i, j]
    n = q.shape[0]
    # Servo portion: xdd_cmd = xdd* + inv(M*) [B* (xd* - J qd) + K* (x* - x) - F^], less Jd qd.
    error = np.empty(6)
    for i in range(3):
        error[i] = target_position[i] - position[i]
    relative = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            relative[i, j] = (
                target_rotation[i, 0] * rotation[j, 0]
                + target_rotation[i, 1] * rotation[j, 1]
                + target_rotation[i, 2] * rotation[j, 2]
            )
    orientation = np.empty(3)
    _so3_log(relative, orientation)
    for i in range(3):
        error[3 + i] = orientation[i]
    velocity_error = np.empty(6)
    for i in range(6):
        s = 0.0
        for k in range(n):
            s += jacobian[i, k] * qd[k]
        velocity_error[i] = target_twist[i] - s
    servo = np.empty(6)
    for i in range(6):
        s = 0.0
        for k in range(6):
            s += damping[i, k] * velocity_error[k] + stiffness[i, k] * error[k]
        servo[i] = s - wrench[i]
    # Null-space posture qdd0 = kp (q0 - q) - kd qd; its task part is folded into the task acceleration.
    qdd_null = np.empty(n)
    for k in range(n):
        qdd_null[k] = posture_stiffness[k] * (posture_position[k] - q[k]) - posture_damping[k] * qd[k]
    task_acceleration = np.empty(6)
    for i in range(6):
        s = 0.0
        for k in range(6):
            s += inertia_inv[i, k] * servo[k]
        t = 0.0
        for k in range(n):
            t += jacobian[i, k] * qdd_null[k]
        task_acceleration[i] = target_acceleration[i] + s - jacobian_dot_qd[i] - t
    # Lambda xdd = solve(J inv(M) J^T, xdd) with two Cholesky factorisations.
    low_m = np.empty((n, n))
    if not _cholesky(mass, low_m):
        return FACTORISATION_FAILED, False
    minv_jt = np.empty((n, 6))
    column = np.empty(n)
    for j in range(6):
        for k in range(n):
            column[k] = jacobian[j, k]
        _cholesky_solve(low_m, column)
        for k in range(n):
            minv_jt[k, j] = column[k]
    lambda_inv = np.empty((6, 6))
    for i in range(6):
        for j in range(6):
            s = 0.0
            for k in range(n):
                s += jacobian[i, k] * minv_jt[k, j]
            lambda_inv[i, j] = s
    low_l = np.empty((6, 6))
    if not _cholesky(lambda_inv, low_l):
        return FACTORISATION_FAILED, False
    _cholesky_solve(low_l, task_acceleration)  # now Lambda (xdd_cmd - Jd qd - J qdd0)
    # tau = C^ + G^ + H^ + M qdd0 + J^T (Lambda (...) + F^), then clipped to the actuator range.
    finite, clipped = True, False
    for k in range(n):
        s = bias[k] + friction[k]
        m = 0.0
        for j in range(n):
            m += mass[k, j] * qdd_null[j]
        f = 0.0
        for i in range(6):
            f += jacobian[i, k] * (task_acceleration[i] + wrench[i])
        value = s + m + f
        tau[k] = value
        finite = finite and math.isfinite(value)
        bounded = min(max(value, torque_low[k]), torque_high[k])
        clipped = clipped or bounded != value
        tau_clipped[k] = bounded
    return (OK if finite else NOT_FINITE), clipped
