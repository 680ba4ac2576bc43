"""Virtual-trajectory segments between policy steps, with consistent position, velocity and acceleration.

Each policy step starts a cubic Hermite segment from the current virtual state
(position *and* velocity, so the trajectory is C¹ across policy steps) to the
new goal, arriving with the segment's mean velocity. Within a segment
``q*, qd*, qdd*`` are exact derivatives of one another. A steady stream of
goals along a line gives constant velocity and zero acceleration; a single
step from rest peaks at ``4 d / T²``.

Orientation moves about the fixed axis of ``log(R_goal R_start^T)``, with a
cubic phase whose initial rate matches the previous angular velocity's
component along that axis, so ``w*`` and ``dw*/dt`` are exact.
"""

from __future__ import annotations

import math

import numpy as np

from .law import CartesianTarget, JointTarget
from .so3 import so3_log


def hermite_weights(elapsed: float, duration: float) -> np.ndarray:
    """Cubic Hermite basis for the knots (p0, v0, p1, v1) at ``elapsed`` in [0, duration].

    Past the end the segment holds its goal at rest; before the start it holds p0.

    Returns:
        shape (3, 4): rows weigh the knots for the value, its first and its second
        time derivative, ``[p, p', p''] = W @ (p0, v0, p1, v1)``.
    """
    if duration <= 0.0:
        raise ValueError(f"duration must be positive, got {duration}")
    if elapsed > duration * (1.0 + 1e-9):
        return _HOLD_GOAL
    return np.array(_hermite_weights(elapsed, duration)).reshape(3, 4)


def _hermite_weights(elapsed: float, T: float) -> list[float]:
    """:func:`hermite_weights` within the segment, flat (12 floats), without checks."""
    u = min(max(elapsed / T, 0.0), 1.0)
    u2, u3 = u * u, u * u * u
    return [
        *(2 * u3 - 3 * u2 + 1, (u3 - 2 * u2 + u) * T, 3 * u2 - 2 * u3, (u3 - u2) * T),
        *((6 * u2 - 6 * u) / T, 3 * u2 - 4 * u + 1, (6 * u - 6 * u2) / T, 3 * u2 - 2 * u),
        *((12 * u - 6) / T**2, (6 * u - 4) / T, (6 - 12 * u) / T**2, (6 * u - 2) / T),
    ]


def _duration(duration: float) -> float:
    duration = float(duration)
    if not duration > 0.0:
        raise ValueError(f"duration must be positive, got {duration}")
    return duration


_HOLD_GOAL = np.array([[0.0, 0.0, 1.0, 0.0], [0.0] * 4, [0.0] * 4])
_HOLD_GOAL.setflags(write=False)


class JointSegment:
    """Joint-space cubic from ``start`` (rad) moving at ``start_velocity`` (rad/s) to ``goal``, shape (n,).

    It arrives with the mean velocity ``(goal - start) / duration``.
    """

    def __init__(
        self, start: np.ndarray, goal: np.ndarray, duration: float, start_velocity: np.ndarray | None = None
    ) -> None:
        self.start, self.goal, self.duration = np.array(start, float), np.array(goal, float), _duration(duration)
        velocity = np.zeros_like(self.start) if start_velocity is None else np.array(start_velocity, float)
        self._knots = np.stack((self.start, velocity, self.goal, (self.goal - self.start) / self.duration))

    def sample(self, elapsed: float) -> JointTarget:
        """Target at ``elapsed`` seconds into the segment (held at the goal, at rest, after it)."""
        if elapsed > self.duration * (1.0 + 1e-9):
            weights = _HOLD_GOAL
        else:
            weights = np.array(_hermite_weights(elapsed, self.duration)).reshape(3, 4)
        position, velocity, acceleration = weights.dot(self._knots)
        return JointTarget(position, velocity, acceleration)


class CartesianSegment:
    """End-effector segment: cubic in position, cubic phase about a fixed axis in orientation.

    Args:
        start_position, goal_position: shape (3,), m, world frame.
        start_rotation, goal_rotation: shape (3, 3).
        duration: s.
        start_twist: the virtual twist [v; w] at the start, shape (6,) (default: at rest).
    """

    def __init__(
        self,
        start_position: np.ndarray,
        start_rotation: np.ndarray,
        goal_position: np.ndarray,
        goal_rotation: np.ndarray,
        duration: float,
        start_twist: np.ndarray | None = None,
    ) -> None:
        self.start_rotation = np.array(start_rotation, float)
        self.goal_rotation = np.array(goal_rotation, float)
        self.duration = _duration(duration)
        twist = np.zeros(6) if start_twist is None else np.asarray(start_twist, float)
        start_position, goal_position = np.array(start_position, float), np.array(goal_position, float)
        rotation = so3_log(self.goal_rotation @ self.start_rotation.T)  # world-frame rotation vector
        angle = float(np.linalg.norm(rotation))
        self._axis = rotation / angle if angle > 0.0 else np.zeros(3)
        # Knots (p0, v0, p1, v1) of the position (3 columns) and of the angle about the fixed axis (1 column).
        self._knots = np.empty((4, 4))
        self._knots[:, :3] = (
            start_position,
            twist[:3],
            goal_position,
            (goal_position - start_position) / self.duration,
        )
        self._knots[:, 3] = (0.0, float(twist[3:] @ self._axis), angle, angle / self.duration)
        # Sampling in one product (what ``sample`` and compiled samplers compute):
        # W (3, 4) @ sample_knots (4, 7) gives [p, angle * axis, angle] and its two time derivatives,
        # i.e. the position, the twist [v; w] and the acceleration, plus the angle; then
        # R(angle) = exp(angle [axis]x) R0 = R0 + sin(angle) [axis]x R0 + (1 - cos(angle)) [axis]x^2 R0.
        self.sample_knots = np.concatenate((self._knots[:, :3], self._knots[:, 3:] * self._axis, self._knots[:, 3:]), 1)
        x, y, z = self._axis
        skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        self.skew_start = skew.dot(self.start_rotation)
        self.skew2_start = skew.dot(self.skew_start)

    def sample(self, elapsed: float) -> CartesianTarget:
        """Target at ``elapsed`` seconds into the segment (held at the goal, at rest, after it)."""
        if elapsed > self.duration * (1.0 + 1e-9):
            weights = _HOLD_GOAL
        else:
            weights = np.array(_hermite_weights(elapsed, self.duration)).reshape(3, 4)
        (position, twist, acceleration) = weights.dot(self.sample_knots)
        angle = float(position[6])
        sin, versine = math.sin(angle), 1.0 - math.cos(angle)
        rotation = self.start_rotation + sin * self.skew_start + versine * self.skew2_start
        return CartesianTarget(position[:3], rotation, twist[:6], acceleration[:6])

    def sample_position(self, elapsed: float) -> np.ndarray:
        """``sample(elapsed).position``, (3,) m, bit for bit (the same product), without the rest of the sample."""
        if elapsed > self.duration * (1.0 + 1e-9):
            weights = _HOLD_GOAL
        else:
            weights = np.array(_hermite_weights(elapsed, self.duration)).reshape(3, 4)
        return weights.dot(self.sample_knots)[0, :3]
