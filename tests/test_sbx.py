"""sbx (SB3's API in JAX) as the off-policy learner (issue 24): the shipped YAMLs, demonstrations, resume,
loading with SB3's API, provenance and the typed errors, through ``impedance-gym train`` and the public API."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from helpers import run_cli

import impedance_gym.policies as policies
from impedance_gym.envs import register_task, task_card, unregister_task
from impedance_gym.policies.artifacts import SBX_ALGOS, algo_class, read_snapshot
from impedance_gym.train.config import read_hyperparams_file, resolve_config
from impedance_gym.train.demonstrations import DemoReplayBuffer, NoDemonstrationSourceError
from impedance_gym.train.exceptions import UnknownAlgoError

UNIT_MASS_V1 = "impedance_gym/UnitMass-v1"
ARM_TASKS = ("impedance_gym/PegInHole-v1", "impedance_gym/Wipe-v1", "impedance_gym/Door-v0")
DEFAULT_TASKS = (*ARM_TASKS, UNIT_MASS_V1)


def test_the_sbx_algorithms_are_sbx_classes_with_sb3s_api() -> None:
    import sbx
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    assert algo_class("sbx_sac") is sbx.SAC and algo_class("sbx_crossq") is sbx.CrossQ
    assert set(SBX_ALGOS) == {"sbx_sac", "sbx_crossq"}
    assert all(issubclass(algo_class(algo), OffPolicyAlgorithm) for algo in SBX_ALGOS)  # checkpoints carry buffers


def test_without_sbx_an_sbx_algo_is_a_typed_error(monkeypatch) -> None:
    import sys

    from impedance_gym.control.exceptions import ImpedanceGymError
    from impedance_gym.policies.artifacts import MissingLearnerError

    monkeypatch.setitem(sys.modules, "sbx", None)  # import sbx raises ImportError
    with pytest.raises(MissingLearnerError, match=r"^sbx_sac needs sbx .*pip install sbx-rl") as error:
        algo_class("sbx_sac")
    assert isinstance(error.value, ImportError) and isinstance(error.value, ImpedanceGymError)


@pytest.mark.parametrize("env_id", DEFAULT_TASKS)
def test_the_default_off_policy_yaml_is_64x64_with_32_fused_updates_at_utd_1_and_rlpd_demonstrations(env_id) -> None:
    hyperparams, _, _ = read_hyperparams_file(env_id, "sbx_sac")
    config = resolve_config(env_id, "sbx_sac", gains="fixed")  # resolves (the demonstration source exists)
    assert config.steps == 300_000 and config.run.demo_episodes == 20 and config.run.demo_ratio == 0.5
    assert hyperparams["policy_kwargs"] == "dict(net_arch=[64, 64], layer_norm=True)"
    assert hyperparams["gradient_steps"] == 32
    assert hyperparams["train_freq"] * hyperparams["n_envs"] == hyperparams["gradient_steps"]  # UTD 1
    wrappers = [next(iter(item.items())) for item in hyperparams["env_wrapper"]]
    wrapper, kwargs = wrappers[0]
    assert wrapper == "impedance_gym.policies.ResidualWrapper"
    if env_id == UNIT_MASS_V1:  # session 11: no dead zone at the fixed zeta's bound, and the success shaped in
        assert kwargs["gain_origin"] == "middle"
        assert wrappers[1:] == [
            ("impedance_gym.policies.shaping.SuccessBonus", {"bonus": 20.0, "hold_rate": 0.5}),
            ("impedance_gym.policies.gain_smoothing.GainSmoothing", {"alpha": 0.3}),  # session 12
        ]
        assert config.env_kwargs["gain_rate_limit"] == {"K": 0.405, "damping_ratio": 0.15}
        noise = hyperparams["use_sde"], hyperparams["sde_sample_freq"], hyperparams["target_entropy"]
        assert noise == (True, -1, 0.0)  # exploration noise held per collection, wider
    else:
        assert kwargs["gain_origin"] == "fixed" and len(wrappers) == 1


def test_an_unknown_algo_lists_the_sbx_ones() -> None:
    with pytest.raises(UnknownAlgoError, match=r"'sbx_crossq', 'sbx_sac', 'td3'\]$"):
        resolve_config(UNIT_MASS_V1, "sbx_td3")


def test_a_task_without_a_scripted_baseline_is_refused_before_any_env_is_built(monkeypatch) -> None:
    # The card reads UnitMass-v1's sbx_sac.yml (demo_episodes 20) but names no baseline to demonstrate with.
    card = dataclasses.replace(
        task_card(UNIT_MASS_V1), id="impedance_gym_test/NoDemos-v0", scripted_policy=None, hand_schedule=None,
        campaigns=(), hyperparams="UnitMass-v1",
    )  # fmt: skip
    register_task(card)

    def no_env(*args, **kwargs):
        raise AssertionError("an env was built")

    monkeypatch.setattr(gym, "make", no_env)
    try:
        with pytest.raises(NoDemonstrationSourceError, match=r"^no demonstration source for 'impedance_gym_test/"):
            resolve_config(card.id, "sbx_sac")
        assert isinstance(NoDemonstrationSourceError("x"), ValueError)
    finally:
        unregister_task(card.id)


def test_the_cli_refuses_an_unknown_algo_before_anything_is_written(tmp_path) -> None:
    result = run_cli("train", "--env", UNIT_MASS_V1, "--algo", "sbx_td3", "--out", str(tmp_path / "x"), timeout=120)
    assert result.returncode == 2 and "unknown algo 'sbx_td3'" in result.stderr
    assert not (tmp_path / "x").exists()


@pytest.mark.slow  # two processes that compile sbx's update (~20 CPU-s each): the slow tier
def test_train_resume_load_and_provenance_through_the_cli(tmp_path) -> None:
    out = tmp_path / "run"
    common = ("--eval-freq", "1000", "--n-eval-episodes", "2", "--checkpoint-freq", "1000", "--out", str(out))
    first = run_cli(
        "train", "--env", UNIT_MASS_V1, "--algo", "sbx_sac", "--gains", "variable_kd", "--seed", "3",
        "--steps", "1024", *common, timeout=600,
    )  # fmt: skip
    assert first.returncode == 0, first.stderr
    pointer = read_snapshot(out / "checkpoints")
    assert pointer["timesteps"] == 1024 and "replay_buffer" in pointer["files"]
    from stable_baselines3.common.save_util import load_from_pkl

    buffer = load_from_pkl(out / "checkpoints" / pointer["files"]["replay_buffer"])
    # 20 whole demonstration episodes of 80 steps, apart from the 1024 online steps
    assert isinstance(buffer, DemoReplayBuffer) and buffer.demos.size() == 20 * 80 and buffer.size() == 1024
    # under the residual wrapper (gain_origin middle): the zero trajectory residual, the fixed gains encoded
    fixed_gains = policies.load(out, snapshot="last").make_env().unwrapped.layout.encode().astype(np.float32)
    assert np.array_equal(np.unique(buffer.demos.actions[: 20 * 80, 0], axis=0), fixed_gains[None])
    second = run_cli("train", "--out", str(out), "--resume", "--steps", "2048", "--no-progress-bar", timeout=600)
    assert second.returncode == 0, second.stderr
    assert "resuming from 1024 steps" in second.stdout
    assert read_snapshot(out / "final")["timesteps"] == 2048
    resumed = load_from_pkl(out / "checkpoints" / read_snapshot(out / "checkpoints")["files"]["replay_buffer"])
    assert resumed.size() == 2048 and resumed.demos.size() == 20 * 80
    # provenance: seed and configuration beside the agent, one record per invocation
    config = yaml.safe_load((out / "config.yaml").read_text())
    assert (config["algo"], config["seed"], config["steps"], config["gains"]) == ("sbx_sac", 3, 2048, "variable_kd")
    assert len(json.loads((out / "provenance.json").read_text())) == 2
    assert len((out / "command.txt").read_text().splitlines()) == 2
    # SB3's API: policies.load, predict, save/load
    import sbx

    agent = policies.load(out, snapshot="final")
    assert isinstance(agent.model, sbx.SAC) and agent.config.algo == "sbx_sac"
    env = agent.make_env()
    obs, _ = env.reset(seed=11)
    action, _ = agent.predict(obs)
    assert action.shape == env.action_space.shape and env.action_space.contains(action)
    agent.model.save(tmp_path / "copy.zip")
    again = sbx.SAC.load(tmp_path / "copy.zip")
    assert np.array_equal(again.predict(agent.normalize_obs(obs), deterministic=True)[0], action)
    # the trained actor is no longer its initialisation
    untrained = sbx.SAC("MlpPolicy", env, seed=3, policy_kwargs={"net_arch": [64, 64], "layer_norm": True})
    observations = np.stack([agent.normalize_obs(env.observation_space.sample()) for _ in range(32)])
    moved = np.abs(agent.model.predict(observations, deterministic=True)[0] - untrained.predict(
        observations, deterministic=True)[0])  # fmt: skip
    assert moved.max() > 1e-3
    env.close()
    # eval --workers 2 of an sbx agent finishes: forked workers of a process running JAX's threads deadlocked
    evaluation = run_cli(
        "eval", "--env", UNIT_MASS_V1, "--agents", str(out), "--fixed-gains", "--episodes", "2", "--seeds", "20",
        "21", "--workers", "2", "--out", str(tmp_path / "eval"), timeout=600,
    )  # fmt: skip
    assert evaluation.returncode == 0, evaluation.stderr
    assert (tmp_path / "eval" / "summary.csv").is_file()


@pytest.mark.slow  # a learning run (~40 CPU-s): the slow tier
def test_sbx_sac_learns_the_demonstrations_value(tmp_path) -> None:
    """A tiny learning check: after 2048 steps of sbx_sac with the demonstrations (RLPD 50/50, 2048 updates), its
    critic's value of the demonstration transitions tracks their discounted returns (Spearman rank correlation
    > 0.5; a critic at its random initialisation has none to speak of)."""
    import jax.numpy as jnp
    from scipy.stats import spearmanr

    run = {"eval_freq": 0, "checkpoint_freq": 2048}
    # The env's own reward, without the YAML's SuccessBonus: its one-off 20 at success makes the discounted
    # returns a step that 2048 updates do not rank yet (rho 0.29 with it, measured); the machinery is the same.
    residual = {"residual_scale": 0.2, "gain_origin": "fixed"}
    plain = {"env_wrapper": [{"impedance_gym.policies.ResidualWrapper": residual}]}
    config = resolve_config(UNIT_MASS_V1, "sbx_sac", gains="fixed", steps=2048, run=run, hyperparams=plain)
    from impedance_gym.train.run import train

    result = train(config, tmp_path / "run", verbose=0)
    pointer = read_snapshot(result.out / "checkpoints")
    from stable_baselines3.common.save_util import load_from_pkl

    buffer = load_from_pkl(result.out / "checkpoints" / pointer["files"]["replay_buffer"])
    model = algo_class("sbx_sac").load(result.out / "checkpoints" / pointer["files"]["model"])
    import pickle

    with open(result.out / "checkpoints" / pointer["files"]["vecnormalize"], "rb") as handle:
        normalizer = pickle.load(handle)
    n = buffer.demos.size()
    obs = normalizer.normalize_obs(buffer.demos.observations[:n, 0])
    actions = buffer.demos.actions[:n, 0]
    rewards, dones = buffer.demos.rewards[:n, 0], buffer.demos.dones[:n, 0]
    returns = np.zeros(n)
    running = 0.0
    for i in reversed(range(n)):
        running = rewards[i] + (0.0 if dones[i] else config.hyperparams["gamma"] * running)
        returns[i] = running
    qf = model.policy.qf_state
    q = qf.apply_fn(qf.params, jnp.asarray(obs), jnp.asarray(actions), rngs={"dropout": model.key})
    rho = spearmanr(np.asarray(q).min(axis=0).ravel(), returns).statistic
    env = policies.load(result.out, snapshot="last").make_env()
    net = {"net_arch": [64, 64], "layer_norm": True}
    untrained = algo_class("sbx_sac")("MlpPolicy", env, seed=0, policy_kwargs=net)
    qf0 = untrained.policy.qf_state
    q0 = qf0.apply_fn(qf0.params, jnp.asarray(obs), jnp.asarray(actions), rngs={"dropout": untrained.key})
    rho0 = spearmanr(np.asarray(q0).min(axis=0).ravel(), returns).statistic
    env.close()
    assert rho > 0.5 and rho > abs(rho0) + 0.3, (rho, rho0)


def test_the_shipped_sbx_yamls_are_package_data() -> None:
    root = Path(policies.__file__).parent.parent / "train" / "hyperparams"
    assert {path.parent.name for path in root.glob("*/sbx_sac.yml")} >= {"PegInHole-v1", "Wipe-v1", "Door-v0",
                                                                      "UnitMass-v1"}  # fmt: skip
