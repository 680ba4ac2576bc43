"""Door-v0: checkers, observation layout, reward terms, seeding, arguments, a scripted policy that opens the door."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import impedance_gym  # noqa: F401  (registers the ids)
from impedance_gym.envs.door_v0 import SUCCESS_ANGLE, DoorEnv
from impedance_gym.policies.scripted import door_hook_and_pull

ENV_ID = "impedance_gym/Door-v0"
TERMS = {"reach", "hinge", "success", "contact_force"}


@pytest.fixture(scope="module")
def env():
    environment = gym.make(ENV_ID, gains="fixed")
    yield environment
    environment.close()


def run_scripted(env, seed, steps, policy=door_hook_and_pull):
    env.reset(seed=seed)
    total, flags, infos = 0.0, [], []
    for _ in range(steps):
        _, reward, terminated, truncated, info = env.step(policy(env))
        total += reward
        flags.append((terminated, truncated))
        infos.append(info)
    return total, flags, infos


@pytest.mark.parametrize(
    ("space", "gains"), [("cartesian", "fixed"), ("cartesian", "variable_kd"), ("joint", "variable_kd")]
)
def test_gymnasium_and_sb3_checkers_pass(space, gains):
    environment = gym.make(ENV_ID, space=space, gains=gains)
    gym_check_env(environment.unwrapped, skip_render_check=True)
    sb3_check_env(environment.unwrapped, warn=True)
    environment.close()


def test_registration_time_limit():
    assert gym.spec(ENV_ID).max_episode_steps == 150


def test_task_observation_layout_at_reset(env):
    obs, info = env.reset(seed=0)
    door = env.unwrapped
    task = obs[door.observation_layout["task"]].astype(np.float64)
    assert task.shape == (7,)
    handle, ee = door.handle_position(), info["ee_pos"]
    np.testing.assert_allclose(task[:3], handle - ee, atol=1e-6)
    normal = np.r_[task[3:5], 0.0]
    assert np.linalg.norm(normal) == pytest.approx(1.0, abs=1e-6)
    assert np.dot(normal, ee - handle) > 0  # the outward normal points from the handle towards the robot
    assert task[5] == pytest.approx(0.0, abs=1e-3) and task[6] == pytest.approx(0.0, abs=1e-2)  # closed, at rest
    # The wrist offset puts the hand's long side (its x axis) along the panel, not across it.
    hand_long_axis = door._ee_pose()[1][:, 0]
    assert abs(np.dot(hand_long_axis, normal)) < np.sin(0.3)


def test_reward_terms_add_up_and_stay_in_range(env):
    env.reset(seed=1)
    env.action_space.seed(1)
    for _ in range(5):
        _, reward, _, _, info = env.step(env.action_space.sample())
        terms = {k.removeprefix("reward/"): v for k, v in info.items() if k.startswith("reward/")}
        assert set(terms) == TERMS
        assert reward == sum(terms.values())
        assert 0.0 <= terms["reach"] <= 0.25 and 0.0 <= terms["hinge"] <= 0.5
        assert terms["success"] in (0.0, 1.0) and -1.0 <= terms["contact_force"] <= 0.0
        assert terms["reach"] == pytest.approx(0.25 * (1 - np.tanh(10 * info["handle_distance"])))


@pytest.mark.parametrize(("force", "penalty"), [(40.0, 0.0), (75.0, -0.5), (150.0, -1.0)])
def test_force_penalty_is_linear_above_the_limit_and_saturates(env, force, penalty):
    env.reset(seed=0)
    env.unwrapped.set_external_wrench(np.array([0.0, 0.0, -force, 0.0, 0.0, 0.0]))  # felt like a contact
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
    env.unwrapped.set_external_wrench(None)
    assert info["contact_force"] == pytest.approx(force, rel=1e-6)
    assert info["reward/contact_force"] == pytest.approx(penalty, abs=1e-9)


def test_same_seed_same_door_different_seed_different_door(env):
    other = gym.make(ENV_ID, gains="fixed")
    obs_a, _ = env.reset(seed=7)
    handle_a = env.unwrapped.handle_position()
    obs_b, _ = other.reset(seed=7)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(handle_a, other.unwrapped.handle_position())
    other.reset(seed=8)
    assert np.linalg.norm(other.unwrapped.handle_position() - handle_a) > 1e-4  # robosuite's placement follows our seed
    other.close()


def test_unknown_and_bad_task_arguments_raise():
    with pytest.raises(TypeError, match="unexpected keyword"):
        gym.make(ENV_ID, use_lach=True)
    with pytest.raises(TypeError, match="use_latch must be a bool, got 'yes'"):
        DoorEnv(use_latch="yes")
    with pytest.raises(ValueError, match="^force_limit must be non-negative and finite, got -1.0$"):
        DoorEnv(force_limit=-1.0)
    with pytest.raises(ValueError, match="robot must be one of \\['Panda'\\] for DoorEnv, got 'Sawyer'"):
        DoorEnv(robot="Sawyer")


def test_latch_variant_observes_the_handle_and_rewards_turning_it():
    environment = gym.make(ENV_ID, use_latch=True, gains="fixed")
    obs, _ = environment.reset(seed=0)
    door = environment.unwrapped
    assert door.sim_env.use_latch
    assert obs.shape == (environment.observation_space.shape[0],)
    assert obs[door.observation_layout["task"]][door.task_observation_layout["latch_angle"]] == pytest.approx(
        door.latch_angle, abs=1e-6
    )
    assert door.observation_layout["task"].stop == obs.shape[0]
    _, reward, _, _, info = environment.step(np.zeros(environment.action_space.shape))
    terms = {k.removeprefix("reward/"): v for k, v in info.items() if k.startswith("reward/")}
    assert set(terms) == TERMS | {"latch"} and reward == sum(terms.values())
    assert "latch_angle" in info
    environment.close()


def test_scripted_policy_opens_the_door_and_the_time_limit_truncates(env):
    total, flags, infos = run_scripted(env, 0, env.spec.max_episode_steps)
    assert not any(terminated for terminated, _ in flags)
    assert [truncated for _, truncated in flags] == [False] * (len(flags) - 1) + [True]
    first = next(i for i, info in enumerate(infos) if info["is_success"])
    assert first < 40  # it takes about 27 steps
    final = infos[-1]
    assert final["hinge_angle"] > SUCCESS_ANGLE and final["is_success"]
    assert final["reward/success"] == 1.0 and final["reward/hinge"] == 0.5
    assert max(info["contact_force"] for info in infos) < 100.0
    assert 190.0 < total < 150 * 1.75  # measured about 210 of a possible 262.5


@pytest.mark.parametrize("seed", [3, 5])
def test_scripted_policy_opens_the_door_within_40_steps_in_other_seeds(env, seed):
    _, _, infos = run_scripted(env, seed, 40)
    assert infos[-1]["hinge_angle"] > SUCCESS_ANGLE and infos[-1]["is_success"]


@pytest.mark.slow  # over a second of CPU: the slow tier (make test-all)
def test_pulling_on_past_the_stop_costs_force_only_with_stiff_gains():
    """A straight pull ignores the arc and the hinge stop: an unbounded stiff spring makes contact force of it,
    a soft one bounded at 5 N complies. (Before issue 10 a fixed 5 cm virtual-target bound did the bounding,
    at any K*: a soft spring without a bound lets the target run away and pulls as hard as the bound allows.)"""

    def straight_pull(environment):
        door = environment.unwrapped
        action = door_hook_and_pull(environment)
        if door.hinge_angle > 0.03:
            if door.pull_direction is None:
                door.pull_direction = door.door_normal()
            action[:3] = 0.5 * door.pull_direction / np.abs(door.pull_direction).max()
        return action

    penalties = {}
    for stiffness, bound in ((100.0, (5.0, 4.0)), (2000.0, None)):
        environment = gym.make(
            ENV_ID, gains="fixed", fixed_gains={"K": [stiffness] * 3 + [50.0] * 3}, max_spring_wrench=bound
        )
        environment.unwrapped.pull_direction = None
        _, _, infos = run_scripted(environment, 0, 80, straight_pull)
        assert max(info["hinge_angle"] for info in infos) > 0.39  # at the stop
        penalties[stiffness] = sum(info["reward/contact_force"] for info in infos)
        environment.close()
    assert penalties[100.0] > -2.0
    assert penalties[2000.0] < -10.0  # measured -20.3
