"""External-wrench feedback on the Panda: sources agree, the perturbation acts at the end effector,
and the sensor's imperfections are what SensorRealism says."""

import numpy as np
import pytest

from impedance_gym.control import ImpedanceGains
from impedance_gym.envs.feedback import ForceTorqueSensorFeedback, SensorRealism
from impedance_gym.envs.impedance_arm import ArmControlConfig
from impedance_gym.envs.robosuite_adapter import make_impedance_arm, make_robosuite_env
from impedance_gym.eval.physics.response import hold_other_actuators, physics_step


@pytest.fixture(scope="module")
def env():
    environment = make_robosuite_env("Lift", initialization_noise=None)
    yield environment
    environment.close()


def holding_arm(env, **config):
    env.reset()
    arm = make_impedance_arm(env, ArmControlConfig(**{"inertia_floor": None, **config}))
    stiff = ImpedanceGains.from_diagonal([2000.0] * 3 + [200.0] * 3, 1.0, [2.0] * 3 + [0.2] * 3)
    arm.command((arm.target.position, arm.target.rotation), stiff)
    hold_other_actuators(arm)
    return arm


@pytest.mark.parametrize("source", ["ideal", "ft_sensor"])
@pytest.mark.parametrize(
    "wrench",
    [np.array([3.0, -4.0, 5.0, 0.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 0.3, -0.2, 0.5]), np.arange(1.0, 7.0)],
)
def test_feedback_reads_minus_the_applied_wrench_at_the_end_effector(env, source, wrench):
    """The robot pushes back on whatever pushes it: the fed-back wrench is -w, at the EE point."""
    arm = holding_arm(env, ext_force_source=source)
    arm.set_external_wrench(wrench)
    for _ in range(500):  # 1 s: settles under the stiff, critically damped hold
        physics_step(arm)
    # F/T: tool loads compensated with the tool's rigid-body model; what is left after 1 s is residual motion.
    np.testing.assert_allclose(arm.wrench_feedback, -wrench, atol=1e-4)


def test_no_feedback_source_reads_zero(env):
    arm = holding_arm(env, ext_force_source="none")
    arm.set_external_wrench(np.array([5.0, 0, 0, 0, 0, 0]))
    physics_step(arm)
    physics_step(arm)
    np.testing.assert_array_equal(arm.wrench_feedback, np.zeros(6))


def test_ft_sensor_compensates_tool_weight_and_inertia_during_motion(env):
    """Free-space motion with no contact: the raw sensor sees the tool's weight and inertial load,
    the compensated reading is zero to within 2 % of the raw dynamic load."""
    arm = holding_arm(env, ext_force_source="ft_sensor")
    soft = ImpedanceGains.from_diagonal([300.0] * 3 + [30.0] * 3, 0.2, [1.0] * 3 + [0.05] * 3)
    goal = arm.target.position + np.array([0.08, -0.05, 0.06])
    arm.command((goal, arm.target.rotation), soft)
    raw, compensated = [], []
    for _ in range(200):
        physics_step(arm)
        raw.append(np.linalg.norm(arm.feedback.raw_reading()[:3]))
        compensated.append(np.linalg.norm(arm.wrench_feedback[:3]))
    tool_weight = arm.feedback.tool_mass * 9.81
    assert min(raw) > 0.5 * tool_weight
    assert max(compensated) < 0.02 * max(raw)


def test_set_external_wrench_validates_and_clears(env):
    arm = holding_arm(env, ext_force_source="ideal")
    with pytest.raises(ValueError, match=r"wrench must have shape \(6,\), got \(3,\)"):
        arm.set_external_wrench(np.ones(3))
    with pytest.raises(ValueError, match="wrench must be finite"):
        arm.set_external_wrench(np.array([np.nan, 0, 0, 0, 0, 0]))
    arm.set_external_wrench(np.ones(6))
    assert np.abs(arm.data.xfrc_applied[arm.tool_body_id]).sum() > 0
    arm.set_external_wrench(None)
    np.testing.assert_array_equal(arm.data.xfrc_applied[arm.tool_body_id], 0.0)


def sensor(env, realism, seed=0):
    model = env.sim.model._model
    arm = holding_arm(env, ext_force_source="ft_sensor")
    feedback = ForceTorqueSensorFeedback(
        model, arm.data, arm.binding.force_sensor_id, arm.binding.torque_sensor_id, realism,
        np.random.default_rng(seed),
    )  # fmt: skip
    return arm, feedback


def test_sensor_noise_and_bias_have_the_stated_statistics(env):
    std = np.array([0.5, 1.0, 2.0, 0.01, 0.02, 0.03])
    bias = np.array([1.0, -2.0, 3.0, 0.1, -0.1, 0.2])
    _, noisy = sensor(env, SensorRealism(noise_std=tuple(std), bias=tuple(bias)))
    _, clean = sensor(env, SensorRealism())
    samples = np.array([noisy.raw_reading() - clean.raw_reading() for _ in range(4000)])
    # 4000 samples: the standard error of the mean is std/63, of the std about std/89; 5 sigma bounds.
    assert (np.abs(samples.mean(axis=0) - bias) < 5 * std / 63).all()
    np.testing.assert_allclose(samples.std(axis=0), std, rtol=5 / 89)


def test_sensor_delay_and_low_pass_filter(env):
    arm, delayed = sensor(env, SensorRealism(delay_steps=3))
    data = arm.data
    adr = env.sim.model._model.sensor_adr[arm.binding.force_sensor_id]
    readings = []
    for value in [0.0, 0.0, 0.0, 0.0, 5.0, 5.0, 5.0, 5.0, 5.0]:
        data.sensordata[adr] = value
        readings.append(delayed.raw_reading()[0])
    assert readings == [0.0] * 7 + [5.0] * 2  # the step at sample 4 comes out at sample 7

    cutoff = 10.0
    _, filtered = sensor(env, SensorRealism(cutoff_hz=cutoff))
    data.sensordata[adr] = 0.0
    filtered.raw_reading()
    data.sensordata[adr] = 1.0
    step_response = np.array([filtered.raw_reading()[0] for _ in range(50)])
    dt = env.sim.model._model.opt.timestep
    expected = 1.0 - np.exp(-2 * np.pi * cutoff * dt * np.arange(1, 51))  # exact for the discrete filter
    np.testing.assert_allclose(step_response, expected, atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"noise_std": -1.0}, "noise_std must be non-negative"),
        ({"bias": (1.0, np.inf, 0, 0, 0, 0)}, "bias must be finite"),
        ({"cutoff_hz": 0.0}, "cutoff_hz must be positive or None, got 0.0"),
        ({"delay_steps": -1}, "delay_steps must be a non-negative integer, got -1"),
        ({"delay_steps": 1.5}, "delay_steps must be a non-negative integer, got 1.5"),
    ],
)
def test_sensor_realism_rejects_bad_values(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SensorRealism(**kwargs)
