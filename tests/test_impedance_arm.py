"""ImpedanceArm on the Panda: model sources agree, clipping is reported, divergence is flagged, not raised."""

import mujoco
import numpy as np
import pytest

from impedance_gym.control import ImpedanceGains
from impedance_gym.envs.impedance_arm import ArmControlConfig
from impedance_gym.envs.robosuite_adapter import make_impedance_arm, make_robosuite_env
from impedance_gym.eval.physics.response import hold_other_actuators, physics_step, record_step_response

GAINS = ImpedanceGains.from_diagonal([500.0] * 3 + [50.0] * 3, 1.0, [2.0] * 3 + [0.2] * 3)


@pytest.fixture(scope="module")
def env():
    environment = make_robosuite_env("Lift", initialization_noise=None)
    yield environment
    environment.close()


def fresh_arm(env, **config):
    env.reset()
    arm = make_impedance_arm(env, ArmControlConfig(**{"inertia_floor": None, **config}))
    hold_other_actuators(arm)
    return arm


@pytest.mark.parametrize("space", ["cartesian", "joint"])
def test_pinocchio_and_mujoco_models_give_the_same_torque(env, space):
    torques = {}
    for model in ("mujoco", "pinocchio"):
        arm = fresh_arm(env, model=model, space=space, ext_force_source="ideal")
        env.sim.data._data.qvel[arm.dof_ids] = np.linspace(-0.5, 0.5, arm.n)  # a moving state
        goal = (arm.target.position + 0.02, arm.target.rotation) if space == "cartesian" else arm.target.position + 0.05
        arm.command(goal, GAINS if space == "cartesian" else None)
        mujoco.mj_step1(arm.model, arm.data)
        arm.compute_torque()
        torques[model] = arm.tau_cmd
        fluid = arm.data.qfrc_fluid[arm.dof_ids].copy()
    # M, bias and J agree to ~1e-13 and so do the joint friction models. robosuite's air drag (density 1.2 on
    # each body's inertia box), which pinocchio cannot model, is off in every scene make_robosuite_env builds.
    assert arm.model.opt.density == 0.0 and arm.model.opt.viscosity == 0.0
    assert not fluid.any()
    np.testing.assert_allclose(torques["mujoco"], torques["pinocchio"], rtol=1e-9, atol=1e-9)


def test_pinocchio_model_closed_loop_deflection(env):
    arm = fresh_arm(env, model="pinocchio", ext_force_source="ft_sensor")
    arm.command((arm.target.position, arm.target.rotation), GAINS)
    response = record_step_response(arm, np.array([0.0, 10.0, 0.0, 0.0, 0.0, 0.0]), 1.5)
    assert response.ee_position[-1, 1] == pytest.approx(10.0 / 500.0, rel=0.03)


def test_unmodelled_friction_degrades_tracking(env):
    """Joint friction and damping left out of the model: tracking a moving target gets worse."""
    errors = {}
    for model_friction in (True, False):
        arm = fresh_arm(env, model_friction=model_friction, ext_force_source="ideal")
        start = arm.target.position.copy()
        squared = []
        for step in range(1, 41):  # 2 s of a 5 cm circle in the x-y plane
            angle = 2 * np.pi * step / 40
            arm.command((start + 0.05 * np.array([np.cos(angle) - 1, np.sin(angle), 0.0]), arm.target.rotation), GAINS)
            for _ in range(25):
                physics_step(arm)
                squared.append(np.sum((arm.data.site_xpos[arm.site_id] - arm.target.position) ** 2))
        errors[model_friction] = np.sqrt(np.mean(squared))
    # Measured: 0.270 mm RMS with the exact model, 0.277 mm with friction and damping unmodelled (0.30 mm before
    # issue 10, when the unmodelled passive force also held robosuite's air drag, now off).
    assert errors[True] < 5e-4
    assert errors[False] > 1.02 * errors[True]


def test_torques_are_clipped_to_the_actuator_range_and_counted(env):
    arm = fresh_arm(env, ext_force_source="ideal")
    stiff = ImpedanceGains.from_diagonal([5000.0] * 3 + [500.0] * 3, 1.0, [0.5] * 3 + [0.05] * 3)
    arm.command((arm.target.position + np.array([0.3, 0.0, 0.0]), arm.target.rotation), stiff)
    for _ in range(25):
        physics_step(arm)
        assert (arm.tau_applied >= arm.torque_low).all() and (arm.tau_applied <= arm.torque_high).all()
    assert arm.clipped_steps > 0
    assert np.abs(arm.tau_cmd).max() > np.abs(arm.tau_applied).max()


def test_non_finite_state_is_flagged_not_raised(env):
    arm = fresh_arm(env, ext_force_source="ft_sensor")
    arm.data.qvel[arm.dof_ids[2]] = np.nan
    torque = arm.compute_torque()
    assert arm.unstable
    np.testing.assert_array_equal(torque, np.zeros(arm.n))


def test_command_rejects_bad_goals_and_gains(env):
    arm = fresh_arm(env)
    with pytest.raises(ValueError, match=r"goal position must have shape \(3,\), got \(2,\)"):
        arm.command((np.zeros(2), np.eye(3)))
    with pytest.raises(ValueError, match="goal rotation must be finite"):
        arm.command((np.zeros(3), np.full((3, 3), np.inf)))
    with pytest.raises(ValueError, match="gains must have 6 axes, got 7"):
        arm.command((np.zeros(3), np.eye(3)), ImpedanceGains.from_diagonal(1.0, 1.0, 1.0, dim=7))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"space": "task"}, "space must be one of \\['cartesian', 'joint'\\], got 'task'"),
        ({"model": "urdf"}, "model must be one of \\['mujoco', 'pinocchio'\\], got 'urdf'"),
        ({"ext_force_source": "joint_torque"}, "ext_force_source must be one of"),
        ({"mass_scale": 0.0}, "mass_scale must be positive and finite, got 0.0"),
    ],
)
def test_config_rejects_unknown_choices(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ArmControlConfig(**kwargs)
