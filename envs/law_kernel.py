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

import ctypes
import functools
import math

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from .feedback import _compensate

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


# -- the whole physics step of the law, compiled (mujoco model, F/T or no feedback) ---------------------------------
#
# ImpedanceArm's Python path reads the model terms and the kinematics with five MuJoCo calls, the F/T sensor with
# two more, and passes some thirty arrays to cartesian_torque: about forty microseconds of call overhead per
# physics step. The kernel below does the same calls from compiled code, through the same C functions (libmujoco's
# mj_fullM, mj_jacSite, mj_jacDot, mj_objectAcceleration, mj_objectVelocity, and numpy's own BLAS for the two
# products numpy computed with it), so every number is bit-identical to the Python path's.


@intrinsic
def _ccall(typingctx, function, arguments):
    """Call the C function at address ``function`` (int64) with ``arguments``, a tuple of int64 (pointers),
    int32 and float64 values, in the platform's C calling convention; returns nothing."""
    signature = types.void(function, arguments)

    def codegen(context, builder, sig, llargs):
        address, values = llargs
        argument_types = [context.get_value_type(t) for t in sig.args[1].types]
        pointer = builder.inttoptr(address, ir.FunctionType(ir.VoidType(), argument_types).as_pointer())
        builder.call(pointer, [builder.extract_value(values, i) for i in range(len(argument_types))])
        return context.get_dummy_value()

    return signature, codegen


@intrinsic
def ccall_double(typingctx, function, arguments):
    """As :func:`_ccall`, for a C function returning a double."""
    signature = types.float64(function, arguments)

    def codegen(context, builder, sig, llargs):
        address, values = llargs
        argument_types = [context.get_value_type(t) for t in sig.args[1].types]
        pointer = builder.inttoptr(address, ir.FunctionType(ir.DoubleType(), argument_types).as_pointer())
        return builder.call(pointer, [builder.extract_value(values, i) for i in range(len(argument_types))])

    return signature, codegen


@intrinsic
def _as_float_pointer(typingctx, address):
    """``address`` (int64) as a ``double*`` for ``numba.carray``."""
    signature = types.CPointer(types.float64)(address)

    def codegen(context, builder, sig, llargs):
        return builder.inttoptr(llargs[0], context.get_value_type(sig.return_type))

    return signature, codegen


def _address(function) -> int:
    return ctypes.cast(function, ctypes.c_void_p).value


@functools.cache
def native_functions() -> np.ndarray | None:
    """Addresses of the C functions :func:`cartesian_physics_step` calls, int64 (:data:`NATIVE_FUNCTIONS` order),
    or None where one is not found (the caller then keeps the Python path).

    libmujoco is the library the ``mujoco`` bindings load; the BLAS is numpy's own (the one ``ndarray.dot`` and
    ``np.linalg.norm`` call), found beside numpy. The caller checks the compiled step against the Python path once
    before it uses it, so a different BLAS (another numpy build) only costs speed, never a changed number.
    """
    import glob
    import os

    import mujoco

    libraries = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    blas_dir = os.path.join(os.path.dirname(os.path.dirname(np.__file__)), "numpy.libs")
    blas_libraries = sorted(glob.glob(os.path.join(blas_dir, "libopenblas*.so*")))
    if not libraries or not blas_libraries:
        return None
    try:
        mj, blas = ctypes.CDLL(libraries[0]), ctypes.CDLL(blas_libraries[0])
        functions = [getattr(mj, name) for name in NATIVE_FUNCTIONS[:5]]
        for suffix in ("64_", "", "_64"):
            try:
                names = ("cblas_dgemv", "cblas_ddot", "cblas_dgemm")
                blas_functions = [getattr(blas, f"{name}{suffix}") for name in names]
                break
            except AttributeError:
                continue
        else:
            return None
    except (OSError, AttributeError):
        return None
    loops = [_numpy_loop(ufunc) for ufunc in (np.tanh, np.cos, np.sin)]
    if any(loop is None for loop in loops):
        return None
    addresses = [_address(f) for f in functions + blas_functions[:2]] + list(loops[0]) + [_address(blas_functions[2])]
    return np.array(addresses + list(loops[1]) + list(loops[2]), dtype=np.int64)


class _UFuncHead(ctypes.Structure):
    """The head of numpy's ``PyUFuncObject`` (numpy/ufuncobject.h, unchanged from numpy 1.x to 2.x)."""

    _fields_ = (
        ("ob_refcnt", ctypes.c_ssize_t), ("ob_type", ctypes.c_void_p), ("nin", ctypes.c_int), ("nout", ctypes.c_int),
        ("nargs", ctypes.c_int), ("identity", ctypes.c_int), ("functions", ctypes.POINTER(ctypes.c_void_p)),
        ("data", ctypes.POINTER(ctypes.c_void_p)), ("ntypes", ctypes.c_int), ("reserved1", ctypes.c_int),
        ("name", ctypes.c_char_p), ("types", ctypes.POINTER(ctypes.c_char)),
    )  # fmt: skip


def _numpy_loop(ufunc: np.ufunc) -> tuple[int, int] | None:
    """(address, data) of the float64 inner loop the unary ``ufunc`` runs (numpy's SIMD tanh, cos and sin, which
    differ from libm's in the last bit), or None if the ufunc's table does not look as expected."""
    head = _UFuncHead.from_address(id(ufunc))
    if (head.nin, head.nout, head.name) != (1, 1, ufunc.__name__.encode()) or not 0 < head.ntypes < 64:
        return None
    double = np.dtype(np.float64).num
    for i in range(head.ntypes):
        if ord(head.types[2 * i]) == double and ord(head.types[2 * i + 1]) == double:
            return int(head.functions[i] or 0), int(head.data[i] or 0)
    return None


NATIVE_FUNCTIONS = (
    "mj_fullM", "mj_jacSite", "mj_jacDot", "mj_objectAcceleration", "mj_objectVelocity", "cblas_dgemv", "cblas_ddot",
    "np.tanh float64 loop", "its data", "cblas_dgemm", "np.cos float64 loop", "its data", "np.sin float64 loop",
    "its data",
)  # fmt: skip
_FULL_M, _JAC_SITE, _JAC_DOT, _OBJECT_ACCELERATION, _OBJECT_VELOCITY, _DGEMV, DDOT, _TANH, _TANH_DATA = range(9)
_DGEMM, _COS, _COS_DATA, _SIN, _SIN_DATA = range(9, 14)
FUNCTIONS_SIZE = len(NATIVE_FUNCTIONS)
_CBLAS_ROW_MAJOR, _CBLAS_NO_TRANS = 101, 111
_MJOBJ_XBODY = 2

# ``dims`` layout (int64): sizes of the MjData buffers read, then the ids.
DIM_NQ, DIM_NV, DIM_NM, DIM_NBODY, DIM_NSITE, DIM_NSENSORDATA = range(6)
DIM_SITE, DIM_SITE_BODY, DIM_FT_SITE, DIM_FT_BODY, DIM_FORCE_ADR, DIM_TORQUE_ADR, DIM_FEEDBACK = range(6, 13)
DIM_TOOL_BODY = 13  # the body an applied wrench acts on (ImpedanceArm.tool_body_id)
DIM_SIZE = 14
FEEDBACK_NONE, FEEDBACK_FT = 0, 1
# ``pointers`` layout (int64): mjModel*, mjData*, then the MjData buffers.
(PTR_MODEL, PTR_DATA, PTR_QPOS, PTR_QVEL, PTR_QM, PTR_QFRC_BIAS, PTR_QFRC_PASSIVE, PTR_SITE_XPOS, PTR_SITE_XMAT,
 PTR_SENSORDATA, PTR_CFRC_EXT, PTR_XMAT, PTR_XPOS, PTR_XIPOS, PTR_XFRC_APPLIED) = range(15)  # fmt: skip
PTR_SIZE = 15
APPLIED_SIZE = 7
"""Length of the applied-wrench block after ``params`` in :func:`physics_step`'s ``values``: a flag (1.0: a wrench
is applied this physics step), then the world-frame wrench [force (N); torque (N·m)] at the end-effector site."""


def params_size(n: int) -> int:
    """Length of :func:`cartesian_physics_step`'s ``params``: the segment, the gains, the posture."""
    return 28 + 9 + 9 + 9 + 1 + 3 * 36 + 3 * n


def consts_size(n: int) -> int:
    """Length of ``consts``: torque range, frictionloss, friction velocity (n each), the tool's com, inertia, mass."""
    return 4 * n + 3 + 9 + 1


@numba.njit(cache=True)
def cartesian_physics_step(
    functions, pointers, dims, qpos_ids, dof_ids, tool_ids, consts, params, tanh_qd, elapsed, record, contact,
    work, out, applied,
):  # fmt: skip
    """One physics step of :class:`~impedance_gym.envs.impedance_arm.ImpedanceArm` in Cartesian space with the
    ``mujoco`` model portion and F/T (plain: no imperfections) or no feedback, as its Python path computes it.

    Args:
        functions: :func:`native_functions`. pointers: ``PTR_*`` addresses. dims: ``DIM_*`` sizes and ids.
        qpos_ids, dof_ids: the arm's qpos and dof indices (n,). tool_ids: the bodies beyond the F/T sensor.
        consts: :func:`consts_size` values. params: :func:`params_size` values (repacked when they change).
        tanh_qd: ``tanh(qd / friction_velocity)`` (n,), from numpy (its tanh is not libm's, bit for bit).
        elapsed: s into the segment. record: fold the last physics step's contact force into ``contact``.
        contact: [peak, sum, count] of the segment's contact force, N (updated only when OK).
        work: scratch, at least ``nv * nv + 12 * nv`` floats. out: tau, clipped tau (n each), wrench (6).
        applied: :data:`APPLIED_SIZE` values: the wrench this physics step applies (flag, wrench), written to
            ``xfrc_applied`` first, as :meth:`ImpedanceArm._write_external_wrench` does.

    Returns:
        ``(status, clipped)`` as :func:`cartesian_torque`; with a status other than OK nothing is written that
        the caller keeps (it runs the Python path, which handles the case).
    """
    n = qpos_ids.shape[0]
    nq, nv, nsite = dims[DIM_NQ], dims[DIM_NV], dims[DIM_NSITE]
    m, d = pointers[PTR_MODEL], pointers[PTR_DATA]
    qpos = numba.carray(_as_float_pointer(pointers[PTR_QPOS]), nq)
    qvel_address = pointers[PTR_QVEL]
    qvel = numba.carray(_as_float_pointer(qvel_address), nv)
    qfrc_bias = numba.carray(_as_float_pointer(pointers[PTR_QFRC_BIAS]), nv)
    qfrc_passive = numba.carray(_as_float_pointer(pointers[PTR_QFRC_PASSIVE]), nv)
    site_xpos = numba.carray(_as_float_pointer(pointers[PTR_SITE_XPOS]), (nsite, 3))
    site_xmat = numba.carray(_as_float_pointer(pointers[PTR_SITE_XMAT]), (nsite, 9))
    if applied[0] != 0.0:
        _write_wrench(pointers, dims, applied)
    q, qd = np.empty(n), np.empty(n)
    for k in range(n):
        q[k] = qpos[qpos_ids[k]]
        qd[k] = qvel[dof_ids[k]]
    # MujocoArmModel.compute: M, bias, friction, J, Jd qd, pose.
    full = work[: nv * nv]
    _ccall(functions[_FULL_M], (m, full.ctypes.data, pointers[PTR_QM]))
    mass = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            mass[i, j] = full[dof_ids[i] * nv + dof_ids[j]]
    bias, friction = np.empty(n), np.empty(n)
    frictionloss = consts[2 * n : 3 * n]
    for k in range(n):
        bias[k] = qfrc_bias[dof_ids[k]]
        friction[k] = frictionloss[k] * tanh_qd[k] - qfrc_passive[dof_ids[k]]
    site = dims[DIM_SITE]
    jac = work[nv * nv : nv * nv + 6 * nv]
    jac_dot = work[nv * nv + 6 * nv : nv * nv + 12 * nv]
    _ccall(functions[_JAC_SITE], (m, d, jac.ctypes.data, jac[3 * nv :].ctypes.data, np.int32(site)))
    jacobian = np.empty((6, n))
    for i in range(6):
        for k in range(n):
            jacobian[i, k] = jac[i * nv + dof_ids[k]]
    position = np.empty(3)
    for i in range(3):
        position[i] = site_xpos[site, i]
    _ccall(
        functions[_JAC_DOT],
        (m, d, jac_dot.ctypes.data, jac_dot[3 * nv :].ctypes.data, position.ctypes.data,
         np.int32(dims[DIM_SITE_BODY])),
    )  # fmt: skip
    jacobian_dot_qd = np.empty(6)
    _ccall(
        functions[_DGEMV],
        (np.int32(_CBLAS_ROW_MAJOR), np.int32(_CBLAS_NO_TRANS), np.int64(6), np.int64(nv), 1.0, jac_dot.ctypes.data,
         np.int64(nv), qvel_address, np.int64(1), 0.0, jacobian_dot_qd.ctypes.data, np.int64(1)),
    )  # fmt: skip
    rotation = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            rotation[i, j] = site_xmat[site, 3 * i + j]
    return _feedback_law_contact(
        functions, pointers, dims, tool_ids, consts, params, q, qd, mass, bias, friction, jacobian, jacobian_dot_qd,
        position, rotation, elapsed, record, contact, out, applied,
    )  # fmt: skip


@numba.njit(cache=True, inline="always")
def _tool_force(pointers, nbody, tool_ids):
    """The force part of ``cfrc_ext`` summed over the tool bodies, in body order as the Python path sums, (3,)."""
    cfrc_ext = numba.carray(_as_float_pointer(pointers[PTR_CFRC_EXT]), (nbody, 6))
    total = np.empty(3)
    for i in range(3):
        total[i] = cfrc_ext[tool_ids[0], 3 + i]
    for b in range(1, tool_ids.shape[0]):
        for i in range(3):
            total[i] += cfrc_ext[tool_ids[b], 3 + i]
    return total


@numba.njit(cache=True, inline="always")
def _write_wrench(pointers, dims, applied):
    """:meth:`ImpedanceArm._write_external_wrench`: the wrench ``applied[1:7]`` into ``xfrc_applied`` of the tool
    body, its torque moved from the end-effector site to the body's centre of mass (as ``cross3``)."""
    nbody, nsite = dims[DIM_NBODY], dims[DIM_NSITE]
    site_xpos = numba.carray(_as_float_pointer(pointers[PTR_SITE_XPOS]), (nsite, 3))
    xipos = numba.carray(_as_float_pointer(pointers[PTR_XIPOS]), (nbody, 3))
    xfrc = numba.carray(_as_float_pointer(pointers[PTR_XFRC_APPLIED]), (nbody, 6))
    site, body = dims[DIM_SITE], dims[DIM_TOOL_BODY]
    a0, a1 = site_xpos[site, 0] - xipos[body, 0], site_xpos[site, 1] - xipos[body, 1]
    a2 = site_xpos[site, 2] - xipos[body, 2]
    b0, b1, b2 = applied[1], applied[2], applied[3]
    xfrc[body, 0], xfrc[body, 1], xfrc[body, 2] = b0, b1, b2
    xfrc[body, 3] = applied[4] + (a1 * b2 - a2 * b1)
    xfrc[body, 4] = applied[5] + (a2 * b0 - a0 * b2)
    xfrc[body, 5] = applied[6] + (a0 * b1 - a1 * b0)


@numba.njit(cache=True)
def _feedback_law_contact(
    functions, pointers, dims, tool_ids, consts, params, q, qd, mass, bias, friction, jacobian, jacobian_dot_qd,
    position, rotation, elapsed, record, contact, out, applied,
):  # fmt: skip
    """The rest of :func:`cartesian_physics_step` once the model terms and kinematics are known: the feedback,
    the law, the contact-force record (its mean of the contact alone: less an applied force, as
    :meth:`ImpedanceArm.record_contact_force`)."""
    n = q.shape[0]
    nbody, nsite = dims[DIM_NBODY], dims[DIM_NSITE]
    m, d = pointers[PTR_MODEL], pointers[PTR_DATA]
    site_xpos = numba.carray(_as_float_pointer(pointers[PTR_SITE_XPOS]), (nsite, 3))
    site_xmat = numba.carray(_as_float_pointer(pointers[PTR_SITE_XMAT]), (nsite, 9))
    torque_low, torque_high = consts[:n], consts[n : 2 * n]
    # The feedback: ForceTorqueSensorFeedback.measure (plain reading) or NoFeedback.
    wrench = out[2 * n :]
    if dims[DIM_FEEDBACK] == FEEDBACK_FT:
        sensordata = numba.carray(_as_float_pointer(pointers[PTR_SENSORDATA]), dims[DIM_NSENSORDATA])
        xmat = numba.carray(_as_float_pointer(pointers[PTR_XMAT]), (nbody, 9))
        xpos = numba.carray(_as_float_pointer(pointers[PTR_XPOS]), (nbody, 3))
        reading = np.empty(6)
        for i in range(3):
            reading[i] = sensordata[dims[DIM_FORCE_ADR] + i]
            reading[3 + i] = sensordata[dims[DIM_TORQUE_ADR] + i]
        ft_body, ft_site = dims[DIM_FT_BODY], dims[DIM_FT_SITE]
        acc, vel = np.zeros(6), np.zeros(6)
        _ccall(functions[_OBJECT_ACCELERATION], (m, d, np.int32(_MJOBJ_XBODY), np.int32(ft_body), acc.ctypes.data,
                                                  np.int32(0)))  # fmt: skip
        _ccall(functions[_OBJECT_VELOCITY], (m, d, np.int32(_MJOBJ_XBODY), np.int32(ft_body), vel.ctypes.data,
                                              np.int32(0)))  # fmt: skip
        tool = consts[4 * n :]
        _compensate(
            reading, site_xmat[ft_site], xmat[ft_body], acc, vel, tool[:3], tool[3:12].reshape(3, 3), tool[12],
            xpos[ft_body], site_xpos[ft_site], position, wrench,
        )  # fmt: skip
    else:
        for i in range(6):
            wrench[i] = 0.0
    # The law (cartesian_torque), its inputs unpacked from params.
    p = params
    status, clipped = cartesian_torque(
        q, qd, mass, bias, friction, jacobian, jacobian_dot_qd, position, rotation,
        p[0:28].reshape(4, 7), p[28:37].reshape(3, 3), p[37:46].reshape(3, 3), p[46:55].reshape(3, 3), p[55], elapsed,
        p[56:92].reshape(6, 6), p[92:128].reshape(6, 6), p[128:164].reshape(6, 6), wrench,
        p[164 : 164 + n], p[164 + n : 164 + 2 * n], p[164 + 2 * n : 164 + 3 * n], torque_low, torque_high,
        out[:n], out[n : 2 * n],
    )  # fmt: skip
    if status != OK or not record:
        return status, clipped
    # ImpedanceArm.record_contact_force: the last physics step's external force on the tool (cfrc_ext).
    total = _tool_force(pointers, nbody, tool_ids)
    force = math.sqrt(ccall_double(functions[DDOT], (np.int64(3), total.ctypes.data, np.int64(1),
                                                        total.ctypes.data, np.int64(1))))  # fmt: skip
    if force > contact[0] or force != force:  # NaN is kept: a diverged step must show
        contact[0] = force
    if applied[0] != 0.0:  # cfrc_ext counts xfrc_applied too: the mean is of contacts alone
        for i in range(3):
            total[i] = total[i] - applied[1 + i]
        force = math.sqrt(ccall_double(functions[DDOT], (np.int64(3), total.ctypes.data, np.int64(1),
                                                            total.ctypes.data, np.int64(1))))  # fmt: skip
    contact[1] += force
    contact[2] += 1.0
    return status, clipped


# ``layout`` of :func:`physics_step` (int64): the functions, the pointers, the dims, n, the number of tool
# bodies, then qpos_ids (n), dof_ids (n), tool_ids.
LAYOUT_N = FUNCTIONS_SIZE + PTR_SIZE + DIM_SIZE


def layout_size(n: int, tool_bodies: int) -> int:
    return LAYOUT_N + 2 + 2 * n + tool_bodies


@numba.njit(cache=True)
def physics_step(layout, values, elapsed, contact, work, out):
    """:func:`cartesian_physics_step` with its inputs packed in two arrays (fewer arguments to unbox: this runs
    at every physics step), and ``tanh(qd / friction_velocity)`` through numpy's own tanh loop.

    ``layout``: see :data:`LAYOUT_N`. ``values``: ``consts`` (:func:`consts_size`), ``params``
    (:func:`params_size`), then the applied wrench (:data:`APPLIED_SIZE`). Returns ``(status, clipped)``;
    ``contact`` and ``out`` as there.
    """
    functions = layout[:FUNCTIONS_SIZE]
    pointers = layout[FUNCTIONS_SIZE : FUNCTIONS_SIZE + PTR_SIZE]
    dims = layout[FUNCTIONS_SIZE + PTR_SIZE : LAYOUT_N]
    n, tools = layout[LAYOUT_N], layout[LAYOUT_N + 1]
    start = LAYOUT_N + 2
    qpos_ids, dof_ids = layout[start : start + n], layout[start + n : start + 2 * n]
    tool_ids = layout[start + 2 * n : start + 2 * n + tools]
    consts_end = 4 * n + 13
    params_end = consts_end + 164 + 3 * n
    consts, params, applied = values[:consts_end], values[consts_end:params_end], values[params_end:]
    qvel = numba.carray(_as_float_pointer(pointers[PTR_QVEL]), dims[DIM_NV])
    scaled, tanh_qd = np.empty(n), np.empty(n)
    friction_velocity = consts[3 * n : 4 * n]
    for k in range(n):
        scaled[k] = qvel[dof_ids[k]] / friction_velocity[k]
    arguments, sizes = np.empty(2, np.int64), np.empty(3, np.int64)
    arguments[0], arguments[1] = scaled.ctypes.data, tanh_qd.ctypes.data
    sizes[0], sizes[1], sizes[2] = n, 8, 8  # the loop's length, then the input's and the output's strides
    _ccall(functions[_TANH], (arguments.ctypes.data, sizes.ctypes.data, sizes[1:].ctypes.data, functions[_TANH_DATA]))
    return cartesian_physics_step(
        functions, pointers, dims, qpos_ids, dof_ids, tool_ids, consts, params, tanh_qd, elapsed, True, contact,
        work, out, applied,
    )  # fmt: skip


@numba.njit(cache=True)
def law_step_with_terms(
    layout, values, q, qd, mass, bias, friction, jacobian, jacobian_dot_qd, position, rotation, elapsed, contact, out
):
    """:func:`physics_step` for a model portion computed outside (pinocchio): the feedback, the law and the
    contact-force record from the given terms and kinematics (shapes as :class:`~impedance_gym.control.ModelTerms`
    and :class:`~impedance_gym.control.EndEffectorKinematics`)."""
    functions = layout[:FUNCTIONS_SIZE]
    pointers = layout[FUNCTIONS_SIZE : FUNCTIONS_SIZE + PTR_SIZE]
    dims = layout[FUNCTIONS_SIZE + PTR_SIZE : LAYOUT_N]
    n, tools = layout[LAYOUT_N], layout[LAYOUT_N + 1]
    tool_ids = layout[LAYOUT_N + 2 + 2 * n : LAYOUT_N + 2 + 2 * n + tools]
    consts_end = 4 * n + 13
    params_end = consts_end + 164 + 3 * n
    applied = values[params_end:]
    if applied[0] != 0.0:
        _write_wrench(pointers, dims, applied)
    return _feedback_law_contact(
        functions, pointers, dims, tool_ids, values[:consts_end], values[consts_end:params_end], q, qd, mass, bias,
        friction, jacobian, jacobian_dot_qd, position, rotation, elapsed, True, contact, out, applied,
    )  # fmt: skip


@numba.njit(cache=True)
def law_step_with_pinocchio(
    layout, values, q, qd, upper, nle, jacobian, position, rotation, jacobian_dot_qd, armature_damping, elapsed,
    contact, out,
):  # fmt: skip
    """:func:`law_step_with_terms` from pinocchio's raw outputs (:meth:`PinocchioArm.raw_terms
    <impedance_gym.envs.dynamics.pinocchio_model.PinocchioArm.raw_terms>`), with what
    :meth:`~impedance_gym.envs.dynamics.pinocchio_model.PinocchioArm.compute` does in numpy done here, the same
    operations in the same order: ``M = upper + diag(armature)`` with its lower triangle from ``upper.T``, and
    ``friction = damping qd + frictionloss tanh(qd / friction_velocity)`` (numpy's tanh loop).
    ``armature_damping``: (2n,). A non-finite q or qd returns FACTORISATION_FAILED (``compute`` raises there).
    """
    functions = layout[:FUNCTIONS_SIZE]
    n = layout[LAYOUT_N]
    for k in range(n):
        if not (math.isfinite(q[k]) and math.isfinite(qd[k])):
            return FACTORISATION_FAILED, False
    consts_end = 4 * n + 13
    consts = values[:consts_end]
    mass = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            if j >= i:
                mass[i, j] = upper[i, j] + (armature_damping[i] if i == j else 0.0)
            else:
                mass[i, j] = upper[j, i]
    scaled, tanh_qd = np.empty(n), np.empty(n)
    frictionloss, friction_velocity = consts[2 * n : 3 * n], consts[3 * n : 4 * n]
    for k in range(n):
        scaled[k] = qd[k] / friction_velocity[k]
    arguments, sizes = np.empty(2, np.int64), np.empty(3, np.int64)
    arguments[0], arguments[1] = scaled.ctypes.data, tanh_qd.ctypes.data
    sizes[0], sizes[1], sizes[2] = n, 8, 8
    _ccall(functions[_TANH], (arguments.ctypes.data, sizes.ctypes.data, sizes[1:].ctypes.data, functions[_TANH_DATA]))
    friction = np.empty(n)
    for k in range(n):
        friction[k] = armature_damping[n + k] * qd[k] + frictionloss[k] * tanh_qd[k]
    bias = np.empty(n)
    for k in range(n):
        bias[k] = nle[k]
    return law_step_with_terms(
        layout, values, q, qd, mass, bias, friction, jacobian, jacobian_dot_qd, position, rotation, elapsed, contact,
        out,
    )  # fmt: skip


# -- a wrench profile, compiled: Polish-v0's spindle (envs/polish_v0.py, PolishV0Env._spindle) ---------------------
#
# The profile runs at every physics step before the law; in Python it costs more than the compiled law itself. Its
# arithmetic is repeated here with the same calls where numpy's differ from libm's or from a plain sum: numpy's own
# float64 cos and sin loops, and OpenBLAS's dgemm for the segment's sample (``W.dot(sample_knots)``).

# ``spindle`` layout (float64): the profile's constants, its state, the user's wrench, the record counts.
(SPINDLE_AMPLITUDE, SPINDLE_PHASE, SPINDLE_FREQ, SPINDLE_RAMP, SPINDLE_START, SPINDLE_THRESHOLD, SPINDLE_TOUCHED,
 SPINDLE_USER_FLAG) = range(8)  # fmt: skip
SPINDLE_USER = 8  # the user's wrench (6), added when SPINDLE_USER_FLAG is 1
SPINDLE_ERRORS, SPINDLE_FORCES = 14, 15  # how many rows of ``errors`` and ``forces`` are filled
SPINDLE_SIZE = 16


@numba.njit(cache=True, inline="always")
def _numpy_unary(functions, index, x):
    """numpy's float64 loop at ``functions[index]`` (its data at ``index + 1``) on the one value ``x``."""
    value, result = np.empty(1), np.empty(1)
    value[0] = x
    arguments, sizes = np.empty(2, np.int64), np.empty(3, np.int64)
    arguments[0], arguments[1] = value.ctypes.data, result.ctypes.data
    sizes[0], sizes[1], sizes[2] = 1, 8, 8
    _ccall(functions[index], (arguments.ctypes.data, sizes.ctypes.data, sizes[1:].ctypes.data, functions[index + 1]))
    return result[0]


@numba.njit(cache=True)
def spindle_wrench(layout, values, spindle, errors, forces, time, elapsed):
    """``PolishV0Env._spindle(time)`` (and the user's wrench added, as ``ImpedanceArm._next_external_wrench``) into
    the applied-wrench block of ``values``, which holds the last physics step's on entry.

    ``spindle``: :data:`SPINDLE_SIZE` values (its touched flag and record counts are updated). ``errors`` (k, 4):
    rows ``(t, x* - x)`` appended before the touch; ``forces`` (k, 2): rows ``(t, F_z)`` after it (the profile's
    ``_step_errors`` and ``_forces_window``). ``time``: the simulation time, s; ``elapsed``: s into the segment.
    """
    functions = layout[:FUNCTIONS_SIZE]
    pointers = layout[FUNCTIONS_SIZE : FUNCTIONS_SIZE + PTR_SIZE]
    dims = layout[FUNCTIONS_SIZE + PTR_SIZE : LAYOUT_N]
    n, tools = layout[LAYOUT_N], layout[LAYOUT_N + 1]
    tool_ids = layout[LAYOUT_N + 2 + 2 * n : LAYOUT_N + 2 + 2 * n + tools]
    params_start = 4 * n + 13
    params = values[params_start : params_start + 164 + 3 * n]
    applied = values[params_start + 164 + 3 * n :]
    nbody, nsite = dims[DIM_NBODY], dims[DIM_NSITE]
    # The contact: cfrc_ext (the last physics step's) on the tool bodies, less the wrench applied then.
    contact = _tool_force(pointers, nbody, tool_ids)
    for i in range(3):
        contact[i] = contact[i] - applied[1 + i]
    wrench = np.zeros(6)
    if spindle[SPINDLE_TOUCHED] != 0.0:
        k = int(spindle[SPINDLE_FORCES])
        forces[k, 0], forces[k, 1] = time, contact[2]
        spindle[SPINDLE_FORCES] = k + 1
    elif (
        math.sqrt(
            ccall_double(
                functions[DDOT], (np.int64(3), contact.ctypes.data, np.int64(1), contact.ctypes.data, np.int64(1))
            )
        )
        > spindle[SPINDLE_THRESHOLD]
    ):
        spindle[SPINDLE_TOUCHED] = 1.0
    else:
        # CartesianSegment.sample(elapsed).position: W (3, 4) . sample_knots (4, 7), numpy's dgemm.
        weights = np.empty((3, 4))
        duration = params[55]
        if elapsed > duration * (1.0 + 1e-9):
            for i in range(3):
                for j in range(4):
                    weights[i, j] = 0.0
            weights[0, 2] = 1.0
        else:
            _hermite_weights(elapsed, duration, weights)
        knots = np.empty((4, 7))
        for i in range(4):
            for j in range(7):
                knots[i, j] = params[7 * i + j]
        sample = np.empty((3, 7))
        _ccall(
            functions[_DGEMM],
            (np.int32(_CBLAS_ROW_MAJOR), np.int32(_CBLAS_NO_TRANS), np.int32(_CBLAS_NO_TRANS), np.int64(3),
             np.int64(7), np.int64(4), 1.0, weights.ctypes.data, np.int64(4), knots.ctypes.data, np.int64(7), 0.0,
             sample.ctypes.data, np.int64(7)),
        )  # fmt: skip
        site_xpos = numba.carray(_as_float_pointer(pointers[PTR_SITE_XPOS]), (nsite, 3))
        site = dims[DIM_SITE]
        k = int(spindle[SPINDLE_ERRORS])
        errors[k, 0] = time
        for i in range(3):
            errors[k, 1 + i] = sample[0, i] - site_xpos[site, i]
        spindle[SPINDLE_ERRORS] = k + 1
        # task_terms.faded_sine at t = time - start: raised_cosine_fade(t, ramp) * A * sin(2 pi f t + phi).
        t = time - spindle[SPINDLE_START]
        ramp = spindle[SPINDLE_RAMP]
        fade = 0.5 - 0.5 * _numpy_unary(functions, _COS, np.pi * min(t, ramp) / ramp)
        sine = _numpy_unary(functions, _SIN, 2.0 * np.pi * spindle[SPINDLE_FREQ] * t + spindle[SPINDLE_PHASE])
        wrench[2] = fade * spindle[SPINDLE_AMPLITUDE] * sine
    applied[0] = 1.0
    if spindle[SPINDLE_USER_FLAG] != 0.0:
        for i in range(6):
            applied[1 + i] = wrench[i] + spindle[SPINDLE_USER + i]
    else:
        for i in range(6):
            applied[1 + i] = wrench[i]


@numba.njit(cache=True)
def spindle_physics_step(layout, values, spindle, errors, forces, time, elapsed, contact, work, out):
    """:func:`spindle_wrench` then :func:`physics_step`: one physics step of Polish-v0's arm, compiled."""
    spindle_wrench(layout, values, spindle, errors, forces, time, elapsed)
    return physics_step(layout, values, elapsed, contact, work, out)
