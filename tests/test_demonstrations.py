"""train.demonstrations: RLPD's symmetric batches, demonstrations at the fixed gains that are the same episodes
for both sides, and the typed errors (issue 24)."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import impedance_gym  # noqa: F401  (registers the ids)
from impedance_gym.envs import register_task, task_card, unregister_task
from impedance_gym.policies import ResidualWrapper
from impedance_gym.train.demonstrations import (
    DemonstrationError,
    DemoReplayBuffer,
    NoDemonstrationSourceError,
    Transition,
    check_demonstration_source,
    collect_demonstrations,
)

UNIT_MASS_V1 = "impedance_gym/UnitMass-v1"
UNIT_MASS_V0 = "impedance_gym/UnitMass-v0"  # ships a sac.yml
SPACES = gym.spaces.Box(-1.0, 1.0, (3,), np.float32), gym.spaces.Box(-1.0, 1.0, (2,), np.float32)


def _transition(reward: float) -> Transition:
    obs = np.full(3, reward, dtype=np.float32)
    return Transition(obs, obs, np.zeros(2, dtype=np.float32), reward, False, False)


def _buffer(demo_ratio: float = 0.5, demos: int = 10, online: int = 10) -> DemoReplayBuffer:
    buffer = DemoReplayBuffer(100, *SPACES, device="cpu", demo_ratio=demo_ratio)
    buffer.add_demonstrations([_transition(1.0)] * demos)
    for _ in range(online):
        obs = np.zeros((1, 3), dtype=np.float32)
        buffer.add(obs, obs, np.zeros((1, 2), dtype=np.float32), np.zeros(1), np.zeros(1), [{}])
    return buffer


@pytest.mark.parametrize(("ratio", "expected"), [(0.5, 128), (0.25, 64), (0.0, 0), (1.0, 256)])
def test_a_batch_draws_its_share_from_the_demonstrations(ratio: float, expected: int) -> None:
    batch = _buffer(ratio).sample(256)
    assert batch.rewards.shape == (256, 1) and int(batch.rewards.sum()) == expected
    assert bool(((batch.observations[:, 0] == 1.0) == (batch.rewards[:, 0] == 1.0)).all())  # rows stay whole


@pytest.mark.parametrize(("ratio", "per_update"), [(0.5, 128), (0.25, 64)])
def test_every_fused_update_of_sbx_gets_its_share(ratio: float, per_update: int) -> None:
    # sbx samples the 32 batches of its fused updates at once and slices them in order: each slice of 256
    # must hold the share, not the first 16 only demonstrations and the last 16 only online data.
    batch = _buffer(ratio).sample(32 * 256)
    per_slice = batch.rewards[:, 0].reshape(32, 256).sum(axis=1)
    assert per_slice.tolist() == [per_update] * 32


def test_before_online_data_a_batch_is_all_demonstrations_and_without_demonstrations_all_online() -> None:
    assert int(_buffer(online=0).sample(64).rewards.sum()) == 64
    assert int(_buffer(demos=0).sample(64).rewards.sum()) == 0


def test_a_demo_ratio_outside_the_unit_interval_is_refused() -> None:
    with pytest.raises(DemonstrationError, match=r"demo_ratio must be in \[0, 1\], got 1.5"):
        DemoReplayBuffer(10, *SPACES, device="cpu", demo_ratio=1.5)


def test_both_sides_get_the_same_episodes_at_the_fixed_gains() -> None:
    fixed = collect_demonstrations(gym.make(UNIT_MASS_V1, gains="fixed"), 2, [7, 8])
    learned = collect_demonstrations(gym.make(UNIT_MASS_V1, gains="variable_kd"), 2, [7, 8])
    assert len(fixed) == len(learned) == 2 * 80
    # The physics is the same to the last bit; only the action differs: the variable side's holds the fixed
    # gains encoded (K* 300 N/m, zeta 1 of UnitMass's defaults), never a varied gain.
    pairs = zip(fixed, learned, strict=True)
    assert all(np.array_equal(a.obs, b.obs) and np.array_equal(a.next_obs, b.next_obs) for a, b in pairs)
    env = gym.make(UNIT_MASS_V1, gains="variable_kd")
    encoded = env.unwrapped.layout.encode()[1:].astype(np.float32)
    assert all(np.array_equal(t.action[1:], encoded) for t in learned)
    assert fixed[0].action.shape == (1,) and learned[0].action.shape == (3,)


def test_under_a_residual_wrapper_a_demonstration_is_the_zero_residual() -> None:
    env = ResidualWrapper(gym.make(UNIT_MASS_V1, gains="variable_kd"), gain_origin="fixed")
    demos = collect_demonstrations(env, 1, [3])
    assert all(not t.action.any() for t in demos)
    plain = collect_demonstrations(gym.make(UNIT_MASS_V1, gains="variable_kd"), 1, [3])
    assert all(np.array_equal(a.obs, b.obs) for a, b in zip(demos, plain, strict=True))
    # gain_origin "middle" passes the gain slice through: the zero trajectory residual and the fixed gains encoded,
    # the same physics
    middle_env = ResidualWrapper(gym.make(UNIT_MASS_V1, gains="variable_kd"), gain_origin="middle")
    middle = collect_demonstrations(middle_env, 1, [3])
    encoded = middle_env.unwrapped.layout.encode().astype(np.float32)
    assert encoded[0] == 0.0 and encoded[1:].any()
    assert all(np.array_equal(t.action, encoded) for t in middle)
    assert all(np.array_equal(a.next_obs, b.next_obs) for a, b in zip(middle, demos, strict=True))


def test_a_task_without_a_scripted_baseline_has_no_demonstration_source() -> None:
    card = dataclasses.replace(
        task_card(UNIT_MASS_V1), id="impedance_gym_test/NoBaseline-v0", scripted_policy=None, hand_schedule=None,
        campaigns=(),
    )  # fmt: skip
    register_task(card)
    try:
        with pytest.raises(NoDemonstrationSourceError, match=r"^no demonstration source for 'impedance_gym_test/"):
            check_demonstration_source(card.id)
    finally:
        unregister_task(card.id)
    with pytest.raises(NoDemonstrationSourceError, match="'Pendulum-v1'"):
        collect_demonstrations(gym.make("Pendulum-v1"), 1, [0])


@pytest.mark.parametrize(("episodes", "seeds"), [(0, [1]), (2, [1]), (True, [1])])
def test_bad_episode_counts_are_refused(episodes: object, seeds: list[int]) -> None:
    with pytest.raises(DemonstrationError, match="demonstration episodes"):
        collect_demonstrations(gym.make(UNIT_MASS_V1), episodes, seeds)  # type: ignore[arg-type]


@pytest.mark.slow  # over a second of CPU: the slow tier (make test-all)
def test_a_training_run_starts_with_the_demonstrations_in_its_buffer(tmp_path) -> None:
    from stable_baselines3.common.save_util import load_from_pkl

    from impedance_gym.policies.artifacts import read_snapshot
    from impedance_gym.train.config import resolve_config
    from impedance_gym.train.run import train

    run = {"demo_episodes": 2, "eval_freq": 0, "checkpoint_freq": 100, "vec_env": "dummy"}
    config = resolve_config(UNIT_MASS_V0, "sac", steps=100, n_envs=1, run=run, hyperparams={"learning_starts": 50})
    result = train(config, tmp_path / "run", verbose=0)
    checkpoints = result.out / "checkpoints"
    buffer = load_from_pkl(checkpoints / read_snapshot(checkpoints)["files"]["replay_buffer"])
    assert isinstance(buffer, DemoReplayBuffer) and buffer.demo_ratio == 0.5
    assert buffer.demos.size() == 2 * 60 and buffer.size() == 100  # two whole episodes, then the online steps
    expected = collect_demonstrations(gym.make(UNIT_MASS_V0, gains="variable_kd"), 2, [70_000, 70_001])
    assert np.array_equal(buffer.demos.observations[:120, 0], np.array([t.obs for t in expected]))
    assert np.array_equal(buffer.demos.actions[:120, 0], np.array([t.action for t in expected]))


def test_demonstrations_are_refused_before_any_env_is_built_for_ppo_and_bad_ratios() -> None:
    from impedance_gym.train.config import resolve_config
    from impedance_gym.train.exceptions import InvalidHyperparamsError

    with pytest.raises(InvalidHyperparamsError, match="demo_episodes needs an off-policy algorithm"):
        resolve_config(UNIT_MASS_V0, "ppo", run={"demo_episodes": 2})
    with pytest.raises(InvalidHyperparamsError, match=r"demo_ratio must be a number in \[0, 1\], got 2"):
        resolve_config(UNIT_MASS_V0, "sac", run={"demo_episodes": 2, "demo_ratio": 2})


def _episode_buffer(n_steps: int, gamma: float) -> DemoReplayBuffer:
    """Demonstrations: one 4-step episode with rewards 1, 2, 3, 4 (terminated); online: one 5-step episode with
    rewards 10, 20, 30, 40, 50 (truncated: its last step bootstraps)."""
    buffer = DemoReplayBuffer(100, *SPACES, device="cpu", demo_ratio=0.5, n_steps=n_steps, gamma=gamma)
    buffer.add_demonstrations(
        [Transition(np.full(3, r, np.float32), np.full(3, r + 1, np.float32), np.zeros(2, np.float32), r, r == 4, False)
         for r in (1.0, 2.0, 3.0, 4.0)]
    )  # fmt: skip
    for i, r in enumerate((10.0, 20.0, 30.0, 40.0, 50.0)):
        obs, last = np.full((1, 3), r, np.float32), i == 4
        buffer.add(obs, obs + 1, np.zeros((1, 2), np.float32), np.array([r]), np.array([last]),
                   [{"TimeLimit.truncated": last}])  # fmt: skip
    return buffer


def test_n_step_returns_are_the_discounted_sums_cut_at_the_episode_end() -> None:
    gamma = 0.5
    buffer = _episode_buffer(3, gamma)
    batch = buffer.sample(2000)
    first = batch.observations[:, 0].numpy()
    returns, discounts, dones = (t[:, 0].numpy() for t in (batch.rewards, batch.discounts, batch.dones))
    nexts = batch.next_observations[:, 0].numpy()
    # demonstrations (terminated at reward 4): 1 + 2/2 + 3/4, 2 + 3/2 + 4/4, 3 + 4/2, 4
    expected = {1.0: (2.75, 4.0, 0.125, 0.0), 2.0: (4.5, 5.0, 0.125, 1.0), 3.0: (5.0, 5.0, 0.25, 1.0),
                4.0: (4.0, 5.0, 0.5, 1.0),
                # online (truncated at 50, so never done): three steps, then what is left of the episode
                10.0: (27.5, 31.0, 0.125, 0.0), 20.0: (45.0, 41.0, 0.125, 0.0), 30.0: (62.5, 51.0, 0.125, 0.0),
                40.0: (65.0, 51.0, 0.25, 0.0), 50.0: (50.0, 51.0, 0.5, 0.0)}  # fmt: skip
    assert set(np.unique(first)) == set(expected)
    for start, (ret, nxt, discount, done) in expected.items():
        rows = first == start
        assert np.allclose(returns[rows], ret, rtol=0, atol=1e-5), start
        assert np.all(nexts[rows] == nxt) and np.allclose(discounts[rows], discount) and np.all(dones[rows] == done)
    assert abs(float((first < 5).mean()) - 0.5) < 1e-9  # still half demonstrations


def test_one_step_samples_are_sb3s_replay_buffer_samples() -> None:
    batch = _episode_buffer(1, 0.99).sample(64)
    assert batch.discounts is None  # sbx then uses its own gamma, as without this buffer
    assert bool((batch.rewards[:, 0] == batch.observations[:, 0]).all())


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"n_steps": 0}, r"n_steps must be an integer >= 1, got 0"),
    ({"n_steps": 2.5}, r"n_steps must be an integer >= 1, got 2.5"),
    ({"n_steps": 3, "gamma": 1.5}, r"gamma must be in \(0, 1\], got 1.5"),
])  # fmt: skip
def test_bad_n_step_settings_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(DemonstrationError, match=message):
        DemoReplayBuffer(10, *SPACES, device="cpu", **kwargs)


@pytest.mark.slow  # a 100-step training run (about 2 s): the slow tier, as the one above
def test_a_runs_n_steps_reaches_the_demonstration_buffer_with_the_runs_gamma(tmp_path) -> None:
    from stable_baselines3.common.save_util import load_from_pkl

    from impedance_gym.policies.artifacts import read_snapshot
    from impedance_gym.train.config import resolve_config
    from impedance_gym.train.run import train

    run = {"demo_episodes": 1, "eval_freq": 0, "checkpoint_freq": 100, "vec_env": "dummy"}
    hyperparams = {"learning_starts": 50, "n_steps": 4, "gamma": 0.9}
    config = resolve_config(UNIT_MASS_V0, "sac", steps=100, n_envs=1, run=run, hyperparams=hyperparams)
    checkpoints = train(config, tmp_path / "run", verbose=0).out / "checkpoints"
    buffer = load_from_pkl(checkpoints / read_snapshot(checkpoints)["files"]["replay_buffer"])
    assert isinstance(buffer, DemoReplayBuffer) and (buffer.n_steps, buffer.gamma) == (4, 0.9)
    assert buffer.demos.n_steps == 4 and float(buffer.sample(8).discounts.max()) <= 0.9 + 1e-6
