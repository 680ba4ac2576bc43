"""API contract of every registered robosuite-backed environment (README and docs/law.md)."""

import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import impedance_gym  # noqa: F401  (registers the ids)
from impedance_gym.envs.action_space import GAINS_MODES
from impedance_gym.envs.tasks import SHIPPED_TASKS

ROBOSUITE_IDS = [card.id for card in SHIPPED_TASKS if card.backend == "robosuite"]
INFO_KEYS = {"ee_pos", "ee_quat", "ee_wrench", "contact_wrench", "K", "B", "M", "tau_cmd", "is_success", "sim_unstable"}


def full_state(env):
    base = env.unwrapped
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(base.model, spec))
    mujoco.mj_getState(base.model, base.data, state, spec)
    target = base.arm.target
    return np.concatenate((state, np.ravel(target.position), [base.elapsed_steps, base.arm.substep]))


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ROBOSUITE_IDS)
@pytest.mark.parametrize("gains", GAINS_MODES)
def test_gymnasium_and_sb3_checkers_pass(env_id, gains):
    env = gym.make(env_id, gains=gains)
    gym_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    env.close()


@pytest.fixture(scope="module", params=ROBOSUITE_IDS)
def env(request):
    environment = gym.make(request.param)
    yield environment
    environment.close()


def test_info_contract_and_reward_terms_add_up(env):
    obs, info = env.reset(seed=0)
    assert INFO_KEYS <= set(info)
    assert env.observation_space.contains(obs)
    for _ in range(3):
        obs, reward, terminated, _truncated, info = env.step(env.action_space.sample())
        assert INFO_KEYS <= set(info)
        terms = {k: v for k, v in info.items() if k.startswith("reward/")}
        assert terms, "every task reports named reward terms"
        assert reward == sum(terms.values())  # exactly: the reward is their sum
        assert info["ee_pos"].shape == (3,) and info["ee_quat"].shape == (4,)
        assert info["ee_wrench"].shape == (6,) and info["contact_wrench"].shape == (6,)
        assert np.linalg.norm(info["ee_quat"]) == pytest.approx(1.0)
        assert not terminated and not info["sim_unstable"]


def test_same_seed_same_rollout_different_seed_different_start(env):
    def rollout(seed):
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        trajectory = [obs]
        for _ in range(5):
            trajectory.append(env.step(env.action_space.sample())[0])
        return np.array(trajectory)

    first, again, other = rollout(3), rollout(3), rollout(4)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first[0], other[0])


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (lambda n: np.full(n, np.nan), "action must be finite, got NaN or inf"),
        (lambda n: np.full(n, np.inf), "action must be finite, got NaN or inf"),
        (lambda n: np.zeros(n + 1), r"action must have shape \(\d+,\), got \(\d+,\)"),
        (lambda n: np.zeros((1, n)), r"action must have shape \(\d+,\), got \(1, \d+\)"),
    ],
)
def test_bad_actions_raise_and_change_nothing(env, action, message):
    env.reset(seed=0)
    env.step(env.action_space.sample())
    before = full_state(env)
    with pytest.raises(ValueError, match=message):
        env.step(action(env.action_space.shape[0]))
    np.testing.assert_array_equal(full_state(env), before)


def test_out_of_range_actions_are_clipped(env):
    env.reset(seed=0)
    _, _, _, _, clipped = env.step(np.full(env.action_space.shape, 1e9))
    env.reset(seed=0)
    _, _, _, _, saturated = env.step(np.ones(env.action_space.shape))
    np.testing.assert_array_equal(clipped["K"], saturated["K"])
    np.testing.assert_array_equal(clipped["ee_pos"], saturated["ee_pos"])


def test_time_limit_truncates_and_never_terminates(env):
    env.reset(seed=0)
    limit = env.spec.max_episode_steps
    zero = np.zeros(env.action_space.shape)
    for step in range(1, limit + 1):
        _, _, terminated, truncated, _ = env.step(zero)
        assert not terminated
        assert truncated == (step == limit)


def test_unknown_keyword_and_inverted_bounds_raise(env):
    with pytest.raises(TypeError, match="unexpected keyword"):
        gym.make(env.spec.id, stiffnes=3.0)
    with pytest.raises(ValueError, match=r"gain_bounds\['K'\] low must not exceed high"):
        gym.make(env.spec.id, gain_bounds={"K": (500.0, 100.0)})


@pytest.mark.slow
def test_pickled_env_continues_identically(env):
    env.reset(seed=5)
    copy = pickle.loads(pickle.dumps(env))
    copy.reset(seed=5)
    env.reset(seed=5)
    action = env.action_space.sample()
    np.testing.assert_array_equal(env.step(action)[0], copy.step(action)[0])
    copy.close()


def test_external_wrench_is_felt_by_the_sensor(env):
    env.reset(seed=0)
    env.unwrapped.set_external_wrench(np.array([0.0, 0.0, 5.0, 0.0, 0.0, 0.0]))
    for _ in range(10):
        _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
    # Robot-on-environment convention: a 5 N push up on the robot reads as -5 N.
    assert info["contact_wrench"][2] == pytest.approx(-5.0, abs=0.5)
    assert info["ee_wrench"][2] == pytest.approx(-5.0, abs=0.5)
    with pytest.raises(ValueError, match=r"wrench must have shape \(6,\)"):
        env.unwrapped.set_external_wrench(np.zeros(5))
    env.unwrapped.set_external_wrench(None)


@pytest.mark.slow
def test_rgb_array_rendering_offscreen():
    env = gym.make(ROBOSUITE_IDS[0], render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # a real picture, not a blank buffer
    env.close()


@pytest.mark.slow
def test_async_vector_env_steps():
    envs = gym.make_vec(ROBOSUITE_IDS[0], num_envs=2, vectorization_mode="async")
    obs, _ = envs.reset(seed=0)
    assert obs.shape[0] == 2
    obs, reward, terminated, _truncated, _ = envs.step(envs.action_space.sample())
    assert reward.shape == (2,) and not terminated.any()
    envs.close()


@pytest.mark.slow  # over a second of CPU: the slow tier (make test-all)
def test_reach_works_on_another_arm():
    env = gym.make("impedance_gym/Reach-v0", robot="Sawyer")
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape))
    assert not terminated and np.isfinite(info["tau_cmd"]).all()
    env.close()


def test_diverging_simulation_ends_the_episode_with_a_flag(env):
    env.reset(seed=0)
    env.unwrapped.data.qvel[:] = np.nan  # an injected fault
    _, _reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
    assert terminated and not truncated and info["sim_unstable"]
    obs, _ = env.reset(seed=0)
    assert np.isfinite(obs).all()


ROLLOUT_DIGEST = """
import hashlib, sys
import gymnasium as gym
import numpy as np
import impedance_gym
env = gym.make(sys.argv[1], ext_force_source="ft_sensor")
env.reset(seed=7)
env.action_space.seed(7)
digest = hashlib.sha256()
for _ in range(4):
    obs, reward, *_ = env.step(env.action_space.sample())
    digest.update(obs.tobytes())
    digest.update(np.float64(reward).tobytes())
print(digest.hexdigest())
"""


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["impedance_gym/Door-v0", "impedance_gym/PegInHole-v0"])
def test_a_seeded_rollout_is_bit_identical_in_another_process(env_id):
    # Within one process two envs agreed while separate processes did not: the F/T tool model was computed
    # from the pose robosuite's first reset drew. Evaluations in separate runs must meet the same episodes.
    import subprocess
    import sys

    digests = {
        subprocess.run([sys.executable, "-c", ROLLOUT_DIGEST, env_id], capture_output=True, text=True, check=True,
                       timeout=300).stdout.strip()
        for _ in range(2)
    }  # fmt: skip
    assert len(digests) == 1, digests
