"""train/sharded_vec_env.py: envs split over processes step exactly as a DummyVecEnv of the same factories."""

from __future__ import annotations

import functools
import multiprocessing as mp

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from impedance_gym.train import config as config_module
from impedance_gym.train.config import resolve_config
from impedance_gym.train.envs import make_training_env
from impedance_gym.train.exceptions import InvalidHyperparamsError, ThreadSettingsError
from impedance_gym.train.sharded_vec_env import ShardedVecEnv, WorkerError, shard_bounds

UNIT_MASS = "impedance_gym/UnitMass-v0"


def short_episodes(n: int) -> list:
    """``n`` UnitMass-v0 factories whose episodes end after 7 steps, so that a few dozen steps cross resets."""
    return [functools.partial(gym.make, UNIT_MASS, max_episode_steps=7) for _ in range(n)]


def test_shard_bounds_split_evenly_and_reject_bad_process_counts():
    assert shard_bounds(5, 2) == [slice(0, 3), slice(3, 5)]
    assert shard_bounds(8, 2) == [slice(0, 4), slice(4, 8)]
    assert shard_bounds(3, 3) == [slice(0, 1), slice(1, 2), slice(2, 3)]
    assert shard_bounds(4, 1) == [slice(0, 4)]
    for processes in (0, 5, 2.0, True):
        with pytest.raises(ValueError, match=r"^processes must be an integer in \[1, n_envs=4\]"):
            shard_bounds(4, processes)


@pytest.mark.slow  # worker processes (about 2.3 s at 2): the slow tier
@pytest.mark.parametrize("processes", [2, 3])
def test_steps_match_a_dummy_vec_env_through_resets(processes):
    reference, sharded = DummyVecEnv(short_episodes(5)), ShardedVecEnv(short_episodes(5), processes=processes)
    try:
        for venv in (reference, sharded):
            venv.seed(11)
        np.testing.assert_array_equal(sharded.reset(), reference.reset())
        assert sharded.reset_infos == reference.reset_infos
        rng = np.random.default_rng(0)
        ends = 0
        for _ in range(20):
            actions = rng.uniform(-1, 1, (5, *reference.action_space.shape)).astype(np.float32)
            reference.step_async(actions)
            sharded.step_async(actions)
            (obs_a, rew_a, done_a, infos_a), (obs_b, rew_b, done_b, infos_b) = (
                reference.step_wait(),
                sharded.step_wait(),
            )
            np.testing.assert_array_equal(obs_b, obs_a)
            np.testing.assert_array_equal(rew_b, rew_a)
            np.testing.assert_array_equal(done_b, done_a)
            for info_a, info_b in zip(infos_a, infos_b, strict=True):
                assert info_a.keys() == info_b.keys()
                if "terminal_observation" in info_a:
                    np.testing.assert_array_equal(info_b["terminal_observation"], info_a["terminal_observation"])
            ends += int(done_a.sum())
        assert ends >= 10  # every env crossed two resets: the per-env seeds and the autoreset were compared
    finally:
        reference.close()
        sharded.close()


def test_per_env_calls_reach_the_env_they_name():
    venv = ShardedVecEnv(short_episodes(4), processes=2)
    try:
        for i in range(4):
            venv.set_attr("marker", 10 + i, indices=[i])
        assert venv.get_attr("marker") == [10, 11, 12, 13]
        assert venv.get_attr("marker", indices=[3, 0]) == [13, 10]  # in the order asked, as DummyVecEnv
        assert venv.get_attr("marker", indices=2) == [12]
        assert venv.env_method("get_wrapper_attr", "marker", indices=[1, 2]) == [11, 12]
        assert venv.env_is_wrapped(gym.wrappers.TimeLimit) == [True] * 4
        with pytest.raises(IndexError, match="env index 4 out of range for 4 envs"):
            venv.get_attr("marker", indices=[4])
    finally:
        venv.close()


@pytest.mark.slow  # starts 8 worker processes: 12-18 s on 2 shared cores
def test_a_worker_error_is_raised_here_with_its_traceback_and_the_env_stays_usable():
    venv = ShardedVecEnv(short_episodes(2), processes=2)
    try:
        venv.reset()
        with pytest.raises(WorkerError, match=r"(?s)an env in a worker process raised:.*no_such_method"):
            venv.env_method("no_such_method", indices=[1])
        venv.step_async(np.zeros((2, *venv.action_space.shape), dtype=np.float32))
        obs, *_ = venv.step_wait()
        assert obs.shape == (2, *venv.observation_space.shape)
    finally:
        venv.close()
    venv = ShardedVecEnv(short_episodes(3), processes=3)
    try:
        venv.reset()
        for i in range(3):
            venv.set_attr("marker", i, indices=[i])
        bad = np.zeros((3, *venv.action_space.shape), dtype=np.float32)
        bad[1] = np.nan  # env 1 steps in the first worker and rejects it
        venv.step_async(bad)
        with pytest.raises(WorkerError, match="NonFiniteError: action must be finite"):
            venv.step_wait()
        assert venv.get_attr("marker") == [0, 1, 2]  # the second worker's step answer was read, not left queued
        venv.step_async(np.zeros_like(bad))
        obs, rewards, *_ = venv.step_wait()
        assert obs.shape == (3, *venv.observation_space.shape) and rewards.shape == (3,)
    finally:
        venv.close()
    broken = [short_episodes(1)[0], functools.partial(gym.make, UNIT_MASS, no_such_kwarg=1)]
    before = set(mp.active_children())
    with pytest.raises(WorkerError, match="no_such_kwarg"):
        ShardedVecEnv(broken, processes=2)
    assert set(mp.active_children()) == before  # the worker was shut down with the error


@pytest.mark.slow  # 7-12 s on 2 shared cores (worker start-up)
def test_close_ends_the_workers_and_is_idempotent():
    venv = ShardedVecEnv(short_episodes(3), processes=3)
    processes = list(venv.processes)
    assert len(processes) == 2 and all(p.is_alive() for p in processes)
    venv.reset()
    venv.step_async(np.zeros((3, *venv.action_space.shape), dtype=np.float32))
    venv.close()  # while a step is pending
    venv.close()
    assert not any(p.is_alive() for p in processes)


def test_bad_process_counts_are_rejected_before_any_env_is_built(monkeypatch):
    monkeypatch.setattr(config_module, "available_cpus", lambda: 2)
    with pytest.raises(ThreadSettingsError, match=r"^processes=3 cannot be honoured: this process may run on 2 CPUs$"):
        resolve_config(UNIT_MASS, "ppo", n_envs=4, run={"vec_env": "sharded", "processes": 3})
    with pytest.raises(
        InvalidHyperparamsError, match=r"vec_env 'sharded' with processes=2 needs n_envs >= processes, got 1$"
    ):
        resolve_config(UNIT_MASS, "ppo", n_envs=1, run={"vec_env": "sharded", "processes": 2})
    with pytest.raises(InvalidHyperparamsError, match=r"^processes must be an integer >= 1, got 0$"):
        resolve_config(UNIT_MASS, "ppo", n_envs=2, run={"vec_env": "sharded", "processes": 0})


@pytest.mark.slow  # 6-7 s on 2 shared cores (worker start-up)
def test_the_training_env_of_a_sharded_run_is_split_over_its_processes(tmp_path):
    config = resolve_config(
        UNIT_MASS, "ppo", n_envs=3, run={"vec_env": "sharded", "processes": 2, "eval_freq": 0, "checkpoint_freq": 0}
    )
    venv = make_training_env(config, tmp_path / "monitor")
    try:
        inner = venv.venv
        assert isinstance(inner, ShardedVecEnv) and inner.shards == [slice(0, 2), slice(2, 3)]
        obs = venv.reset()
        assert obs.shape == (3, *venv.observation_space.shape)
    finally:
        venv.close()
    assert sorted(p.name for p in (tmp_path / "monitor").iterdir()) == [f"env{i}.monitor.csv" for i in range(3)]
