"""The virtual trajectory between policy steps: its samples are exact derivatives of one another,
and consecutive segments join with continuous position and velocity."""

import numpy as np
import pytest

from impedance_gym.control import so3_exp, so3_log
from impedance_gym.control.trajectory import CartesianSegment, JointSegment, hermite_weights

DURATION = 0.05
H = 1e-7  # finite-difference step, s; central differences of a cubic are exact up to rounding


def central_difference(f, t):
    return (f(t + H) - f(t - H)) / (2 * H)


def test_hermite_endpoints_and_hold():
    knots = np.array([1.0, 2.0, 3.0, 4.0])  # p0, v0, p1, v1
    value, rate, _ = hermite_weights(0.0, DURATION) @ knots
    assert (value, rate) == pytest.approx((1.0, 2.0))
    value, rate, _ = hermite_weights(DURATION, DURATION) @ knots
    assert (value, rate) == pytest.approx((3.0, 4.0))
    value, rate, curvature = hermite_weights(2 * DURATION, DURATION) @ knots  # past the end: goal, at rest
    assert (value, rate, curvature) == (3.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="duration must be positive, got 0.0"):
        hermite_weights(0.0, 0.0)


def test_joint_segment_is_consistent_and_joins_smoothly():
    first = JointSegment(np.zeros(3), np.array([0.1, -0.2, 0.3]), DURATION)
    end = first.sample(DURATION)
    second = JointSegment(end.position, np.array([0.25, -0.3, 0.3]), DURATION, end.velocity)
    start = second.sample(0.0)
    np.testing.assert_allclose(start.position, end.position, atol=1e-15)
    np.testing.assert_allclose(start.velocity, end.velocity, atol=1e-12)
    for segment in (first, second):
        for t in np.linspace(0.002, DURATION - 0.002, 5):
            sample = segment.sample(t)
            fd_velocity = central_difference(lambda x, s=segment: s.sample(x).position, t)
            fd_acceleration = central_difference(lambda x, s=segment: s.sample(x).velocity, t)
            np.testing.assert_allclose(sample.velocity, fd_velocity, atol=1e-6)
            np.testing.assert_allclose(sample.acceleration, fd_acceleration, atol=1e-4)


def test_steady_stream_of_goals_gives_constant_velocity():
    velocity = np.array([0.1, 0.0, -0.05])
    segment = JointSegment(np.zeros(3), velocity * DURATION, DURATION, velocity)
    for t in np.linspace(0.0, DURATION, 6):
        np.testing.assert_allclose(segment.sample(t).velocity, velocity, atol=1e-12)
        np.testing.assert_allclose(segment.sample(t).acceleration, 0.0, atol=1e-10)


def test_cartesian_segment_angular_velocity_matches_rotation_derivative():
    start_rotation = so3_exp(np.array([0.2, 0.1, -0.4]))
    goal_rotation = so3_exp(np.array([0.0, 0.3, 0.5])) @ start_rotation
    start_twist = np.array([0.1, -0.2, 0.0, 0.0, 0.5, 0.9])
    segment = CartesianSegment(
        np.zeros(3), start_rotation, np.array([0.05, 0.0, -0.02]), goal_rotation, DURATION, start_twist
    )
    np.testing.assert_allclose(segment.sample(0.0).twist[:3], start_twist[:3])
    for t in np.linspace(0.002, DURATION - 0.002, 5):
        sample = segment.sample(t)
        rotation_rate = central_difference(lambda x: segment.sample(x).rotation, t)
        omega_skew = rotation_rate @ sample.rotation.T
        omega = np.array([omega_skew[2, 1], omega_skew[0, 2], omega_skew[1, 0]])
        np.testing.assert_allclose(sample.twist[3:], omega, atol=1e-6)
        np.testing.assert_allclose(
            sample.twist[:3], central_difference(lambda x: segment.sample(x).position, t), atol=1e-6
        )
        np.testing.assert_allclose(
            sample.acceleration, central_difference(lambda x: segment.sample(x).twist, t), atol=1e-4
        )
    end = segment.sample(DURATION)
    np.testing.assert_allclose(so3_log(end.rotation @ goal_rotation.T), 0.0, atol=1e-12)


def test_cartesian_sample_position_is_the_sample_s_position_bit_for_bit():
    rng = np.random.default_rng(7)
    for _ in range(50):
        start_rotation, goal_rotation = so3_exp(rng.normal(size=3)), so3_exp(rng.normal(size=3))
        segment = CartesianSegment(rng.normal(size=3), start_rotation, rng.normal(size=3), goal_rotation, DURATION,
                                   rng.normal(size=6))  # fmt: skip
        for t in (0.0, *rng.uniform(0.0, DURATION, 5), DURATION, 1.5 * DURATION):
            np.testing.assert_array_equal(segment.sample_position(t), segment.sample(t).position)
