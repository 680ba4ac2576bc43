"""Orientation error on SO(3): the rotation vector of ``R_target @ R.T``."""

from __future__ import annotations

import math

import numpy as np

_SMALL_ANGLE = 1e-7


def so3_log(rotation: np.ndarray) -> np.ndarray:
    """Rotation vector (axis times angle, rad) of a rotation matrix, angle in [0, pi].

    Args:
        rotation: shape (3, 3), a proper rotation matrix.

    Returns:
        shape (3,), ``w`` with ``expm([w]x) == rotation``.
    """
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotation.tolist()  # scalar math: this runs at 500 Hz
    antisym = (r21 - r12, r02 - r20, r10 - r01)  # = 2 sin(angle) * axis
    cos_angle = min(max((r00 + r11 + r22 - 1.0) * 0.5, -1.0), 1.0)
    sin_angle = 0.5 * math.sqrt(antisym[0] ** 2 + antisym[1] ** 2 + antisym[2] ** 2)
    # atan2 is well conditioned over [0, pi]; arccos loses half the digits near 0 and pi.
    angle = math.atan2(sin_angle, cos_angle)
    if angle < _SMALL_ANGLE or sin_angle > 1e-4:
        scale = 0.5 if angle < _SMALL_ANGLE else angle / (2.0 * sin_angle)
        return np.array((antisym[0] * scale, antisym[1] * scale, antisym[2] * scale))
    # Near pi, sin -> 0: take the axis from the symmetric part, (R + R^T)/2 = cos I + (1 - cos) a a^T.
    outer = 0.5 * (rotation + rotation.T) - cos_angle * np.eye(3)
    column = int(np.argmax(np.diag(outer)))
    axis = outer[:, column] / np.linalg.norm(outer[:, column])
    if axis @ np.array(antisym) < 0.0:
        axis = -axis
    return axis * angle


def orientation_error(target_rotation: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """World-frame rotation vector taking ``rotation`` to ``target_rotation``.

    Args:
        target_rotation: shape (3, 3), desired orientation R*.
        rotation: shape (3, 3), current orientation R.

    Returns:
        shape (3,), rad: ``log(R* R^T)``. For a small error it equals the
        integral of the angular-velocity difference, so ``K* e`` is a torque spring.
    """
    return so3_log(target_rotation.dot(rotation.T))


def so3_exp(rotation_vector: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues), shape (3,) -> (3, 3)."""
    x, y, z = rotation_vector.tolist()
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < _SMALL_ANGLE:
        a, b = 1.0, 0.5  # series of sin(t)/t and (1 - cos t)/t²
    else:
        a, b = math.sin(angle) / angle, (1.0 - math.cos(angle)) / angle**2
    return np.array(
        [
            [1.0 - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y],
            [b * x * y + a * z, 1.0 - b * (x * x + z * z), b * y * z - a * x],
            [b * x * z - a * y, b * y * z + a * x, 1.0 - b * (x * x + y * y)],
        ]
    )


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` for 3-vectors; ``np.cross`` costs ~15 µs per call, this ~1 µs (it runs at 500 Hz)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
