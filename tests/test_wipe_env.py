"""Wipe-v0: checkers, the wiping tool's sensing, reward terms, seeding, arguments, scripted wipers that wipe."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import impedance_gym  # noqa: F401  (registers the ids)
from impedance_gym.envs.action_space import GAINS_MODES
from impedance_gym.envs.feedback import ForceTorqueSensorFeedback
from impedance_gym.envs.wipe_v0 import WipeEnv
from impedance_gym.policies.scripted import WipeSweep

ENV_ID = "impedance_gym/Wipe-v0"
TERMS = {"wiped", "reach", "force_tracking", "excess_force", "collision"}
EPISODE_STEPS = gym.spec(ENV_ID).max_episode_steps  # the one statement of the episode length


@pytest.fixture(scope="module")
def env():
    environment = gym.make(ENV_ID, gains="fixed")
    yield environment
    environment.close()


@pytest.fixture(scope="module")
def greedy_run(env):
    """One scripted greedy episode (seed 0), recorded: the most expensive thing here, shared by several tests."""
    env.reset(seed=0)
    policy = WipeSweep(env, "greedy")
    policy.reset()
    steps = []
    for _ in range(EPISODE_STEPS):  # WipeSweep reads the env, not the observation
        _, reward, terminated, truncated, info = env.step(policy.action(None))
        steps.append((reward, terminated, truncated, info))
    return steps


@pytest.mark.slow
@pytest.mark.parametrize("gains", GAINS_MODES)
def test_gymnasium_and_sb3_checkers_pass(gains):
    environment = gym.make(ENV_ID, gains=gains)
    gym_check_env(environment.unwrapped, skip_render_check=True)
    sb3_check_env(environment.unwrapped, warn=True)
    environment.close()


def test_registration_and_wiping_tool(env):
    assert EPISODE_STEPS == 200 == WipeEnv(gains="fixed").episode_steps  # built directly, it reads the registration
    wipe = env.unwrapped
    assert wipe.sim_env.action_dim == 0  # the tool has no dof: robosuite's action is empty
    assert wipe._gripper_dim == 0
    m = wipe.model
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in wipe.arm.tool_body_ids]
    assert names == ["gripper0_right_wiping_gripper", "gripper0_right_eef"]
    # The F/T site sits in the tool body, and every one of the tool's collision geoms is beyond it.
    tool_geoms = wipe.sim_env.robots[0].gripper["right"].contact_geoms
    bodies = {int(m.geom_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g)]) for g in tool_geoms}
    assert bodies <= set(wipe.arm.tool_body_ids.tolist())
    assert wipe.arm.feedback.tool_mass == pytest.approx(0.03)


def test_robosuite_horizon_does_not_end_the_episode():
    environment = WipeEnv(gains="fixed")
    environment.reset(seed=0)
    environment.sim_env.horizon = (
        2  # robosuite would raise "executing action in terminated episode" without ignore_done
    )
    for _ in range(4):
        _, _, terminated, truncated, info = environment.step(np.zeros(environment.action_space.shape))
        assert not terminated and not truncated and not info["sim_unstable"]
    environment.close()


def test_reset_draws_table_and_trail_reproducibly(env):
    wipe = env.unwrapped

    def draw(seed):
        obs, info = env.reset(seed=seed)
        return obs, wipe.table_height, wipe.marker_positions.copy(), info

    obs, height, markers, info = draw(1)
    obs_again, height_again, markers_again, _ = draw(1)
    np.testing.assert_array_equal(obs, obs_again)
    assert height == height_again
    np.testing.assert_array_equal(markers, markers_again)
    _, other_height, other_markers, _ = draw(2)
    assert other_height != height
    assert not np.allclose(other_markers, markers)
    # The trail lies on the (moved) table top, within robosuite's coverage area.
    draw(1)
    assert -0.02 <= height <= 0.02
    np.testing.assert_allclose(markers[:, 2], wipe.table_top[2])
    table = mujoco.mj_name2id(wipe.model, mujoco.mjtObj.mjOBJ_GEOM, "table_collision")
    assert wipe.table_top[2] == pytest.approx(wipe.data.geom_xpos[table][2] + wipe.model.geom_size[table][2])
    assert (np.abs(markers[:, :2] - wipe.table_top[:2]) <= [0.15, 0.24]).all()
    assert info["wiped_count"] == 0 and not info["is_success"] and info["table_height"] == height


def test_two_envs_same_seed_same_rollout():
    first, second = WipeEnv(gains="fixed"), WipeEnv(gains="fixed")
    trajectories = []
    for environment in (first, second):
        obs, _ = environment.reset(seed=7)
        policy = WipeSweep(environment, "greedy")
        policy.reset()
        trajectory = [obs]
        for _ in range(15):
            trajectory.append(environment.step(policy.action(None))[0])
        trajectories.append(np.array(trajectory))
        environment.close()
    np.testing.assert_array_equal(*trajectories)


def test_task_observation_layout(env):
    obs, info = env.reset(seed=3)
    wipe = env.unwrapped
    task = obs[wipe.observation_layout["task"]].astype(np.float64)
    assert task.shape == (12,)
    ee = info["ee_pos"]
    np.testing.assert_allclose(task[:3], ee - wipe.table_top, atol=1e-6)
    assert task[3] == pytest.approx(-wipe.force_target / 10.0, abs=1e-6)  # no contact: zero force, minus the target
    offsets = wipe.marker_positions - ee
    nearest = offsets[np.argmin(np.linalg.norm(offsets, axis=1))]
    np.testing.assert_allclose(task[4:7], nearest, atol=1e-6)
    np.testing.assert_allclose(task[7:10], offsets.mean(axis=0), atol=1e-6)
    assert task[10] == 0.0 and task[11] == 0.0
    assert env.observation_space.shape == obs.shape


def test_reward_terms_add_up_and_wiping_is_rewarded_once(greedy_run):
    for reward, _, _, info in greedy_run:
        terms = {k[len("reward/") :]: v for k, v in info.items() if k.startswith("reward/")}
        assert set(terms) == TERMS
        assert reward == sum(terms.values())
        assert 0.0 <= terms["reach"] <= 0.1
        assert -1.0 <= terms["force_tracking"] <= 0.0 and -5.0 <= terms["excess_force"] <= 0.0
        assert info["force_error"] == pytest.approx(info["normal_force"] - 10.0)
        band = max(0.0, 5.0 - info["normal_force"]) + max(0.0, info["normal_force"] - 15.0)
        assert info["force_band_error"] == pytest.approx(band)
        assert info["in_contact"] == (info["normal_force"] > 1.0)
    final = greedy_run[-1][3]
    assert sum(info["reward/wiped"] for _, _, _, info in greedy_run) == final["wiped_count"]
    counts = [info["wiped_count"] for _, _, _, info in greedy_run]
    assert counts == sorted(counts)
    assert final["wiped_fraction"] == final["wiped_count"] / 100


def test_time_limit_truncates_and_never_terminates(greedy_run):
    flags = [(terminated, truncated) for _, terminated, truncated, _ in greedy_run]
    assert flags[:-1] == [(False, False)] * (EPISODE_STEPS - 1)
    assert flags[-1] == (False, True)


def test_scripted_greedy_wipes_most_of_the_trail(greedy_run):
    final = greedy_run[-1][3]
    assert final["wiped_fraction"] >= 0.9
    assert sum(reward for reward, *_ in greedy_run) > 60.0
    contact = [info for *_, info in greedy_run if info["in_contact"]]
    assert len(contact) > EPISODE_STEPS // 2
    # Pressing down: the robot exerts a downward force on the table.
    assert np.median([info["contact_wrench"][2] for info in contact]) < -5.0
    assert np.median([info["ee_wrench"][2] for info in contact]) < -5.0
    assert not any(info["arm_collision"] or info["sim_unstable"] for *_, info in greedy_run)


def test_sensor_reads_the_contact_force_while_pressing(env):
    env.reset(seed=0)
    policy = WipeSweep(env, "greedy")
    policy.reset()
    in_contact = 0
    for _ in range(EPISODE_STEPS):
        *_, info = env.step(policy.action(None))
        in_contact = in_contact + 1 if info["in_contact"] else 0
        if in_contact == 10:
            break
    assert info["in_contact"]
    # Compare the compensated sensor with the truth at the same instant (info's ee_wrench is one physics step older).
    wipe = env.unwrapped
    sensor = ForceTorqueSensorFeedback(
        wipe.model, wipe.data, wipe.arm.binding.force_sensor_id, wipe.arm.binding.torque_sensor_id
    )
    position = wipe._ee_pose()[0]
    measured, truth = sensor.measure(position), wipe._truth.measure(position)
    assert truth[2] < -5.0
    np.testing.assert_allclose(measured[:3], truth[:3], atol=0.02)
    np.testing.assert_allclose(measured[3:], truth[3:], atol=0.01)


@pytest.mark.slow  # over a second of CPU: the slow tier (make test-all)
def test_scripted_raster_wipes_some_markers(env):
    env.reset(seed=1)
    policy = WipeSweep(env, "raster")
    policy.reset()
    for _ in range(EPISODE_STEPS):
        *_, info = env.step(policy.action(None))
    assert info["wiped_count"] > 0


def test_success_fraction():
    environment = gym.make(ENV_ID, gains="fixed", success_fraction=0.05)
    environment.reset(seed=0)
    policy = WipeSweep(environment, "greedy")
    policy.reset()
    for _ in range(EPISODE_STEPS):
        *_, info = environment.step(policy.action(None))
        if info["wiped_count"] >= 5:
            break
    assert info["is_success"] and info["wiped_fraction"] < 1.0
    environment.close()


def test_bad_arguments_raise():
    with pytest.raises(TypeError, match="unexpected keyword"):
        gym.make(ENV_ID, table_hieght_range=(0.0, 0.0))
    with pytest.raises(
        ValueError, match=r"^force_band must be a finite \(low, high\) pair with low <= high, got \(15.0, 5.0\)$"
    ):
        gym.make(ENV_ID, force_band=(15.0, 5.0))
    with pytest.raises(ValueError, match="force_limit must exceed"):
        gym.make(ENV_ID, force_limit=10.0)
    with pytest.raises(
        ValueError,
        match=r"^table_height_range must be a finite \(low, high\) pair with low <= high, got \(0.05, -0.05\)$",
    ):
        gym.make(ENV_ID, table_height_range=(0.05, -0.05))
    with pytest.raises(ValueError, match=r"^table_height_range must lie within \[-0.1, 0.1\], got \(0.0, 0.5\)$"):
        gym.make(ENV_ID, table_height_range=(0.0, 0.5))
    with pytest.raises(ValueError, match=r"^success_fraction must be in \(0.0, 1.0\], got 0.0$"):
        gym.make(ENV_ID, success_fraction=0.0)
    with pytest.raises(ValueError, match="mode must be"):
        WipeSweep(None, "spiral")  # checked before the env is read
