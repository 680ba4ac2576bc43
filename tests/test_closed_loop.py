"""The Panda under the law against the analytic mass-spring-damper (robosuite + MuJoCo, exact model).

A 10 N wrench step is applied at the end effector of an arm at rest; the
response is fitted with the second-order step response. Tolerances (from the
foundation issue): static deflection within 3 %, natural frequency and damping
ratio within 10 %.

These are free-space pushes, so the inertia floor (which keeps the delayed
force loop stable against *stiff contact*, see test_stability.py) is off:
the point here is that any M*, far below or far above the arm's own, is realised.
"""

import mujoco
import numpy as np
import pytest

from impedance_gym.control import ImpedanceGains
from impedance_gym.envs.impedance_arm import ArmControlConfig
from impedance_gym.envs.robosuite_adapter import make_impedance_arm, make_robosuite_env
from impedance_gym.eval.physics.response import fit_second_order, record_step_response

FORCE = 10.0  # N
STATIC_TOL = 0.03
DYNAMIC_TOL = 0.10
ROT_K, ROT_M = 50.0, 0.2  # rotational gains held fixed, N·m/rad and kg·m²


@pytest.fixture(scope="module")
def env():
    environment = make_robosuite_env("Lift", initialization_noise=None)
    yield environment
    environment.close()


def cartesian_arm(env, source, stiffness, inertia, damping_ratio, **config):
    env.reset()
    arm = make_impedance_arm(env, ArmControlConfig(ext_force_source=source, inertia_floor=None, **config))
    gains = ImpedanceGains.from_diagonal([stiffness] * 3 + [ROT_K] * 3, damping_ratio, [inertia] * 3 + [ROT_M] * 3)
    arm.command((arm.target.position, arm.target.rotation), gains)
    return arm


def site_jacobian(arm):
    jacp, jacr = np.zeros((3, arm.model.nv)), np.zeros((3, arm.model.nv))
    mujoco.mj_forward(arm.model, arm.data)
    mujoco.mj_jacSite(arm.model, arm.data, jacp, jacr, arm.site_id)
    return np.vstack((jacp, jacr))[:, arm.dof_ids]


def translational_task_inertia(arm):
    """1 / (J M^-1 J^T)_xx: the inertia a force along x meets when nothing shapes it."""
    mass = np.zeros((arm.model.nv, arm.model.nv))
    mujoco.mj_fullM(arm.model, mass, arm.data.qM)
    mass = mass[np.ix_(arm.dof_ids, arm.dof_ids)]
    jacobian = site_jacobian(arm)
    return 1.0 / (jacobian @ np.linalg.solve(mass, jacobian.T))[0, 0]


def settled(signal, response, seconds=0.1):
    return signal[response.time > response.time[-1] - seconds].mean(axis=0)


@pytest.mark.parametrize("source", ["ideal", "ft_sensor"])
@pytest.mark.parametrize("stiffness", [200.0, 500.0, 1000.0])
@pytest.mark.parametrize("axis", [0, 2])
def test_constant_force_deflects_by_inverse_stiffness_along_the_force(env, source, stiffness, axis):
    arm = cartesian_arm(env, source, stiffness, inertia=2.0, damping_ratio=1.0)
    wrench = np.zeros(6)
    wrench[axis] = FORCE
    response = record_step_response(arm, wrench, seconds=2.0)
    deflection = settled(response.ee_position, response)
    expected = FORCE / stiffness
    assert deflection[axis] == pytest.approx(expected, rel=STATIC_TOL)
    off_axis = np.delete(deflection, axis)
    assert np.abs(off_axis).max() < STATIC_TOL * expected


@pytest.mark.parametrize("source", ["ideal", "ft_sensor"])
@pytest.mark.parametrize("inertia", [0.5, 2.0, 30.0])  # the Panda's task inertia along x here is about 9 kg
def test_step_response_has_designed_frequency_and_damping(env, source, inertia):
    stiffness, damping_ratio = 500.0, 0.3
    arm = cartesian_arm(env, source, stiffness, inertia, damping_ratio)
    designed_frequency = np.sqrt(stiffness / inertia)
    seconds = max(1.5, 12.0 / designed_frequency)
    response = record_step_response(arm, np.array([FORCE, 0, 0, 0, 0, 0]), seconds)
    fit = fit_second_order(response.time, response.ee_position[:, 0], designed_frequency)
    assert fit.natural_frequency == pytest.approx(designed_frequency, rel=DYNAMIC_TOL)
    assert fit.damping_ratio == pytest.approx(damping_ratio, rel=DYNAMIC_TOL)
    apparent_inertia = FORCE / fit.steady_state / fit.natural_frequency**2
    assert apparent_inertia == pytest.approx(inertia, rel=DYNAMIC_TOL)


def test_inertia_far_from_the_arms_is_really_far(env):
    """Guards the claim above: M* = 0.5 and 30 kg are each over 3x away from the arm's own inertia."""
    env.reset()
    arm = make_impedance_arm(env, ArmControlConfig())
    task_inertia = translational_task_inertia(arm)
    assert 3 * 0.5 < task_inertia < 30.0 / 3


def test_without_force_feedback_the_inertia_is_not_shaped(env):
    """With tau_ext^ = 0 the environment meets the arm's own inertia, not M*.

    In free space the loop still rings at sqrt(K*/M*), but force and stiffness
    are both scaled by Lambda/M*, so the apparent inertia (F / x_ss) / wn² is Lambda.
    """
    inertia = 2.0
    arm = cartesian_arm(env, "none", 500.0, inertia, 0.3)
    task_inertia = translational_task_inertia(arm)
    response = record_step_response(arm, np.array([FORCE, 0, 0, 0, 0, 0]), 1.5)
    fit = fit_second_order(response.time, response.ee_position[:, 0], np.sqrt(500.0 / inertia))
    apparent_inertia = FORCE / fit.steady_state / fit.natural_frequency**2
    assert abs(apparent_inertia - inertia) > 2.0 * inertia  # far from M* ...
    assert apparent_inertia == pytest.approx(task_inertia, rel=0.15)  # ... and close to Lambda


def test_perturbed_model_leaves_a_steady_state_error(env):
    """Model masses 20 % too large: the gravity error is a disturbance the spring must carry.

    Measured here: about 2.7 mm of sag-or-lift at K* = 500 N/m, against < 0.01 mm with the exact model.
    """
    errors = {}
    for mass_scale in (1.0, 1.2):
        arm = cartesian_arm(env, "ft_sensor", 500.0, 2.0, 1.0, mass_scale=mass_scale)
        response = record_step_response(arm, np.zeros(6), seconds=2.0)
        errors[mass_scale] = float(np.linalg.norm(settled(response.ee_position, response)))
    assert errors[1.0] < 1e-5
    assert 1e-3 < errors[1.2] < 1e-2


@pytest.mark.parametrize("source", ["ideal", "ft_sensor"])
@pytest.mark.parametrize("stiffness", [200.0, 400.0, 800.0])
def test_joint_space_static_deflection_is_inverse_stiffness_times_torque(env, source, stiffness):
    """The push at the end effector is the joint torque J(q)^T F; at rest K* dq = J(q_final)^T F exactly."""
    env.reset()
    arm = make_impedance_arm(env, ArmControlConfig(space="joint", ext_force_source=source, inertia_floor=None))
    arm.command(arm.target.position, ImpedanceGains.from_diagonal(np.full(7, stiffness), 1.0, np.full(7, 0.5)))
    wrench = np.array([FORCE, 0.0, FORCE, 0.0, 0.0, 0.0])
    response = record_step_response(arm, wrench, seconds=2.0)
    expected = site_jacobian(arm).T @ wrench / stiffness
    deflection = settled(response.joint_position, response)
    assert np.linalg.norm(deflection - expected) < STATIC_TOL * np.linalg.norm(expected)


@pytest.mark.parametrize("source", ["ideal", "ft_sensor"])
@pytest.mark.parametrize(("stiffness", "inertia"), [(300.0, 0.5), (300.0, 2.0), (600.0, 8.0)])
def test_joint_space_step_response_has_designed_frequency_and_damping(env, source, stiffness, inertia):
    """Small deflections (< 0.05 rad, overshoot included) keep J^T F nearly constant: decoupled MSDs per joint."""
    env.reset()
    arm = make_impedance_arm(env, ArmControlConfig(space="joint", ext_force_source=source, inertia_floor=None))
    damping_ratio = 0.3
    arm.command(
        arm.target.position, ImpedanceGains.from_diagonal(np.full(7, stiffness), damping_ratio, np.full(7, inertia))
    )
    designed_frequency = np.sqrt(stiffness / inertia)
    response = record_step_response(
        arm, np.array([FORCE, 0.0, FORCE, 0.0, 0.0, 0.0]), max(1.5, 12.0 / designed_frequency)
    )
    joint = int(np.argmax(np.abs(response.joint_position[-1])))
    assert np.abs(response.joint_position).max() < 0.05
    fit = fit_second_order(response.time, response.joint_position[:, joint], designed_frequency)
    assert fit.natural_frequency == pytest.approx(designed_frequency, rel=DYNAMIC_TOL)
    assert fit.damping_ratio == pytest.approx(damping_ratio, rel=DYNAMIC_TOL)


@pytest.mark.parametrize(("stiffness", "inertia"), [(100.0, 0.5), (300.0, 2.0), (300.0, 8.0)])
def test_joint_space_under_a_constant_joint_torque_is_the_designed_msd(env, stiffness, inertia):
    """A truly constant external joint torque (qfrc_applied), fed back by ideal joint-torque sensing:
    each joint deflects by tau/K* and rings at sqrt(K*/M*) with the designed damping ratio."""
    env.reset()
    arm = make_impedance_arm(env, ArmControlConfig(space="joint", ext_force_source="ideal", inertia_floor=None))
    damping_ratio = 0.3
    arm.command(
        arm.target.position, ImpedanceGains.from_diagonal(np.full(7, stiffness), damping_ratio, np.full(7, inertia))
    )
    # N·m, within every joint's range; 8 N·m keeps the 0.1 N·m of joint stiction (which the smooth
    # friction model cannot cancel at rest) near 1 % of the deflection
    torque = np.array([8.0, -9.0, 8.0, 9.0, -8.0, 8.0, 8.0])
    arm.set_external_joint_torque(torque)
    designed_frequency = np.sqrt(stiffness / inertia)
    # Long enough for the ringing to decay to e^-6 before the settled window.
    response = record_step_response(arm, np.zeros(6), max(2.0, 6.0 / (damping_ratio * designed_frequency)))
    deflection = settled(response.joint_position, response)
    np.testing.assert_allclose(deflection, torque / stiffness, rtol=STATIC_TOL)
    fit = fit_second_order(response.time, response.joint_position[:, 1], designed_frequency)
    assert fit.natural_frequency == pytest.approx(designed_frequency, rel=DYNAMIC_TOL)
    assert fit.damping_ratio == pytest.approx(damping_ratio, rel=DYNAMIC_TOL)
