"""The seed's impedance law as pure functions (no robosuite, no MuJoCo).

Control-law partitioning (seed Eq. 2): ``tau = alpha * qdd_cmd + beta``.

* Model portion: ``alpha = M^(q)``, ``beta = C^ + H^ + G^ + tau_ext^``.
* Servo portion (seed Eq. 4):
  ``qdd_cmd = qdd* - inv(M*) [B* (qd - qd*) + K* (q - q*) + tau_ext^]``.

With an exact model and exact feedback the closed loop is
``M* (qdd* - qdd) + B* (qd* - qd) + K* (q* - q) = tau_ext``.

Sign convention (as in the seed's Eq. 1): ``tau_ext`` / ``wrench_ext`` is what
the robot exerts *on the environment*, i.e. minus the contact force acting on
the robot. A force F pushing the end effector therefore moves it by ``inv(K*) F``.

The Cartesian variant replaces q by the end-effector pose (position plus an
SO(3) orientation error), M^ by the operational-space inertia
``Lambda = inv(J inv(M) J^T)``, the bias by ``mu + F_ext^``, and adds a
dynamically consistent null-space posture term.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .exceptions import NonFiniteError
from .gains import ImpedanceGains
from .so3 import orientation_error
from .terms import EndEffectorKinematics, ModelTerms
from .validation import check_shape


class JointTarget(NamedTuple):
    """Virtual trajectory sample in joint space: q* (rad), qd* (rad/s), qdd* (rad/s²), each (n,)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class CartesianTarget(NamedTuple):
    """Virtual trajectory sample of the end effector, world frame.

    Attributes:
        position: x*, shape (3,), m.
        rotation: R*, shape (3, 3).
        twist: xd* = [v*; w*], shape (6,), m/s and rad/s.
        acceleration: xdd*, shape (6,), m/s² and rad/s².
    """

    position: np.ndarray
    rotation: np.ndarray
    twist: np.ndarray
    acceleration: np.ndarray


class NullSpacePosture(NamedTuple):
    """Joint-space PD posture acting only in the null space of the task.

    Attributes:
        position: q0, shape (n,), rad.
        stiffness: kp, shape (n,), 1/s² (an acceleration gain: qdd0 = kp (q0 - q) - kd qd).
        damping: kd, shape (n,), 1/s.
    """

    position: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray


def _check_gains(gains: ImpedanceGains, dim: int) -> None:
    check_shape("gains.stiffness", gains.stiffness, (dim, dim))


def _check_model(model: ModelTerms, n: int) -> None:
    check_shape("model.mass_matrix", model.mass_matrix, (n, n))
    check_shape("model.bias", model.bias, (n,))
    check_shape("model.friction", model.friction, (n,))


def _raise_non_finite(named_inputs: dict[str, object]) -> None:
    """Name the first non-finite input (only called once the output is known to be non-finite)."""
    for name, value in named_inputs.items():
        arrays = value if isinstance(value, tuple) else (value,)
        if not all(np.isfinite(np.asarray(a, dtype=np.float64)).all() for a in arrays):
            raise NonFiniteError(name)
    raise NonFiniteError("result (ill-conditioned model)")


def joint_impedance_acceleration(
    q: np.ndarray,
    qd: np.ndarray,
    target: JointTarget,
    gains: ImpedanceGains,
    tau_ext: np.ndarray,
    check_shapes: bool = True,
) -> np.ndarray:
    """Servo portion in joint space (seed Eq. 4).

    Args:
        q, qd: measured joint positions (rad) and velocities (rad/s), shape (n,).
        target: the virtual trajectory sample (q*, qd*, qdd*).
        gains: M*, B*, K*, each (n, n).
        tau_ext: fed-back external torque the robot exerts on the environment, shape (n,), N·m.
        check_shapes: False skips the shape checks, for a caller that checks them once per policy step.

    Returns:
        qdd_cmd, shape (n,), rad/s².
    """
    if check_shapes:
        n = q.shape[0]
        for name, value in (
            ("qd", qd),
            ("target.position", target.position),
            ("target.velocity", target.velocity),
            ("target.acceleration", target.acceleration),
            ("tau_ext", tau_ext),
        ):
            check_shape(name, value, (n,))
        _check_gains(gains, n)
    # ndarray.dot rather than @: a third of the call overhead on these small arrays (the law runs at 500 Hz).
    restoring = gains.damping.dot(qd - target.velocity) + gains.stiffness.dot(q - target.position) + tau_ext
    return target.acceleration - gains.inertia_inv.dot(restoring)


def joint_impedance_torque(
    q: np.ndarray,
    qd: np.ndarray,
    target: JointTarget,
    gains: ImpedanceGains,
    model: ModelTerms,
    tau_ext: np.ndarray,
    check_shapes: bool = True,
) -> np.ndarray:
    """The full joint-space law ``tau = M^ qdd_cmd + C^ + H^ + G^ + tau_ext^`` (seed Eq. 2 and 4).

    Args:
        q, qd: measured joint state, shape (n,), rad and rad/s.
        target: virtual trajectory sample.
        gains: designed M*, B*, K*, each (n, n).
        model: model terms evaluated at (q, qd).
        tau_ext: external-torque feedback, shape (n,), N·m (robot on environment).
        check_shapes: False skips the shape checks, for a caller that checks them once per policy
            step (non-finite inputs are caught either way).

    Returns:
        tau_cmd, shape (n,), N·m.

    Raises:
        ShapeError: an input has the wrong shape.
        NonFiniteError: an input holds NaN or inf.
    """
    if check_shapes:
        _check_model(model, q.shape[0])
    qdd_cmd = joint_impedance_acceleration(q, qd, target, gains, tau_ext, check_shapes)
    tau = model.mass_matrix.dot(qdd_cmd) + model.bias + model.friction + tau_ext
    # NaN and inf propagate, so one check of the output catches every bad input.
    if not _all_finite(tau):
        _raise_non_finite({"q": q, "qd": qd, "target": tuple(target), "tau_ext": tau_ext, "model": tuple(model)})
    return tau


def pose_error(target: CartesianTarget, kinematics: EndEffectorKinematics) -> np.ndarray:
    """``x* - x`` on R³ x SO(3): [p* - p; log(R* R^T)], shape (6,), m and rad."""
    error = np.empty(6)
    error[:3] = target.position - kinematics.position
    error[3:] = orientation_error(target.rotation, kinematics.rotation)
    return error


def operational_space_inertia(mass_matrix: np.ndarray, jacobian: np.ndarray) -> np.ndarray:
    """Lambda = inv(J inv(M) J^T), shape (6, 6), from M (n, n) and J (6, n).

    Near a singularity ``J inv(M) J^T`` loses rank; the pseudo-inverse then
    keeps the law finite (the singular direction gets no task inertia).
    """
    lambda_inv = jacobian.dot(np.linalg.solve(mass_matrix, jacobian.T))
    try:
        return np.linalg.inv(lambda_inv)
    except np.linalg.LinAlgError:
        return np.linalg.pinv(lambda_inv, rcond=1e-8, hermitian=True)


def _servo_acceleration(kinematics, twist, target, gains, wrench_ext) -> np.ndarray:
    spring = gains.stiffness.dot(pose_error(target, kinematics))
    return target.acceleration + gains.inertia_inv.dot(gains.damping.dot(target.twist - twist) + spring - wrench_ext)


def _all_finite(values: np.ndarray) -> bool:
    """``np.isfinite(values).all()``, a quarter of its cost when true (a dot product is inf or NaN
    whenever an entry is; it may also overflow, and then the exact test decides)."""
    return math.isfinite(values.dot(values)) or bool(np.isfinite(values).all())


def _check_cartesian_target(target: CartesianTarget, gains: ImpedanceGains, wrench_ext: np.ndarray) -> None:
    for name, value in (
        ("target.twist", target.twist),
        ("target.acceleration", target.acceleration),
        ("wrench_ext", wrench_ext),
    ):
        check_shape(name, value, (6,))
    check_shape("target.position", target.position, (3,))
    check_shape("target.rotation", target.rotation, (3, 3))
    _check_gains(gains, 6)


def cartesian_impedance_acceleration(
    kinematics: EndEffectorKinematics,
    twist: np.ndarray,
    target: CartesianTarget,
    gains: ImpedanceGains,
    wrench_ext: np.ndarray,
) -> np.ndarray:
    """Servo portion in task space: ``xdd* + inv(M*) [B* (xd* - xd) + K* (x* - x) - F_ext^]``.

    Args:
        kinematics: end-effector pose (and Jacobian) at the measured q.
        twist: measured end-effector twist J qd = [v; w], shape (6,), m/s and rad/s.
        target: virtual trajectory sample.
        gains: M*, B*, K*, each (6, 6), translation then rotation.
        wrench_ext: fed-back wrench the robot exerts on the environment at the
            end-effector point, world frame, [force (N); torque (N·m)], shape (6,).

    Returns:
        xdd_cmd, shape (6,), m/s² and rad/s².
    """
    check_shape("twist", twist, (6,))
    _check_cartesian_target(target, gains, wrench_ext)
    return _servo_acceleration(kinematics, twist, target, gains, wrench_ext)


def check_cartesian_shapes(
    q: np.ndarray,
    qd: np.ndarray,
    kinematics: EndEffectorKinematics,
    target: CartesianTarget,
    gains: ImpedanceGains,
    model: ModelTerms,
    wrench_ext: np.ndarray,
    posture: NullSpacePosture | None = None,
) -> None:
    """The shape checks of :func:`cartesian_impedance_torque` (same arguments) alone.

    Raises:
        ShapeError: an input has the wrong shape.
    """
    n = q.shape[0]
    check_shape("qd", qd, (n,))
    _check_model(model, n)
    check_shape("kinematics.jacobian", kinematics.jacobian, (6, n))
    check_shape("kinematics.jacobian_dot_qd", kinematics.jacobian_dot_qd, (6,))
    _check_cartesian_target(target, gains, wrench_ext)
    if posture is not None:
        for name, value in (
            ("posture.position", posture.position),
            ("posture.stiffness", posture.stiffness),
            ("posture.damping", posture.damping),
        ):
            check_shape(name, value, (n,))


def cartesian_impedance_torque(
    q: np.ndarray,
    qd: np.ndarray,
    kinematics: EndEffectorKinematics,
    target: CartesianTarget,
    gains: ImpedanceGains,
    model: ModelTerms,
    wrench_ext: np.ndarray,
    posture: NullSpacePosture | None = None,
    check_shapes: bool = True,
) -> np.ndarray:
    """The 6-D law: ``tau = J^T (Lambda^ xdd_cmd + mu^ + F_ext^) + N^T tau_null``.

    Partitioning in task space: ``alpha = Lambda^``,
    ``beta = mu^ + F_ext^`` with ``mu^ = Lambda^ (J inv(M^) (C^ + G^ + H^) - Jd qd)``.
    The null-space torque ``N^T (M^ qdd0 + C^ + G^ + H^)`` uses the dynamically
    consistent ``N^T = I - J^T Lambda^ J inv(M^)``, so it cannot disturb the task,
    and it compensates the bias in the null space. The two bias parts add up to
    exactly ``C^ + G^ + H^``, which is how it is computed.

    Args:
        q, qd: measured joint state, shape (n,), rad and rad/s.
        kinematics: end-effector kinematics at q (pose, J (6, n), Jd qd).
        target: virtual trajectory sample.
        gains: M*, B*, K*, each (6, 6).
        model: model terms at (q, qd).
        wrench_ext: external-wrench feedback, shape (6,), [N; N·m], robot on environment.
        posture: optional null-space posture; None adds no posture torque.
        check_shapes: False skips the shape checks, for a caller that checks them once per policy
            step (non-finite inputs are caught either way).

    Returns:
        tau_cmd, shape (n,), N·m.

    Raises:
        ShapeError: an input has the wrong shape.
        NonFiniteError: an input holds NaN or inf.
    """
    jacobian = kinematics.jacobian
    if check_shapes:
        check_cartesian_shapes(q, qd, kinematics, target, gains, model, wrench_ext, posture)
    xdd_cmd = _servo_acceleration(kinematics, jacobian.dot(qd), target, gains, wrench_ext)
    task_inertia = operational_space_inertia(model.mass_matrix, jacobian)
    task_acceleration = xdd_cmd - kinematics.jacobian_dot_qd
    tau = model.bias + model.friction
    if posture is not None:
        # N^T M qdd0 = M qdd0 - J^T Lambda J qdd0: fold the second part into the task force.
        qdd_null = posture.stiffness * (posture.position - q) - posture.damping * qd
        task_acceleration = task_acceleration - jacobian.dot(qdd_null)
        tau = tau + model.mass_matrix.dot(qdd_null)
    tau = tau + jacobian.T.dot(task_inertia.dot(task_acceleration) + wrench_ext)
    if not _all_finite(tau):
        _raise_non_finite(
            {"q": q, "qd": qd, "kinematics": tuple(kinematics), "target": tuple(target), "wrench_ext": wrench_ext,
             "model": tuple(model), "posture": tuple(posture) if posture is not None else ()}
        )  # fmt: skip
    return tau
