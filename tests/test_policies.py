"""policies/: scripted baselines, the fixed-gains wrapper, loading agents (shipped ones and run directories)."""

from __future__ import annotations

import shutil

import gymnasium as gym
import numpy as np
import pytest
from helpers import RandomPolicy

import impedance_gym.policies as policies
from impedance_gym.envs import task_cards
from impedance_gym.policies import (
    AgentNotFoundError,
    FixedGainsPolicy,
    FixedGainsWrapper,
    MissingCheckpointError,
    NoScriptedPolicyError,
    run_episodes,
    scripted_policy,
)
from impedance_gym.train.config import resolve_config
from impedance_gym.train.run import train

UNIT_MASS = "impedance_gym/UnitMass-v0"


@pytest.fixture(scope="module")
def unit_mass():
    env = gym.make(UNIT_MASS)
    yield env
    env.close()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A tiny PPO run on UnitMass (1024 steps, one evaluation, normalised observations)."""
    out = tmp_path_factory.mktemp("runs") / "ppo"
    config = resolve_config(
        UNIT_MASS,
        "ppo",
        seed=3,
        steps=1024,
        n_envs=1,
        hyperparams={"n_steps": 256, "batch_size": 64, "n_epochs": 2},
        run={"eval_freq": 512, "n_eval_episodes": 2, "checkpoint_freq": 512},
    )
    train(config, out, verbose=0)
    return out


# -- scripted baselines ------------------------------------------------------------------------


def test_every_registered_baseline_names_an_importable_class():
    import importlib

    entries = {card.id: card.scripted_policy for card in task_cards() if card.scripted_policy is not None}
    assert set(entries) >= {UNIT_MASS, "impedance_gym/Reach-v0"}
    for entry in entries.values():
        module, _, name = entry.partition(":")
        assert issubclass(getattr(importlib.import_module(module), name), policies.ScriptedPolicy)


def test_no_baseline_for_a_foreign_env_is_a_typed_error():
    env = gym.make("Pendulum-v1")
    with pytest.raises(NoScriptedPolicyError, match=r"^no scripted policy for 'Pendulum-v1'; registered: \["):
        scripted_policy(env)


@pytest.mark.slow  # over a second of CPU: the slow tier (make test-all)
def test_unit_mass_baseline_beats_random_and_sometimes_succeeds(unit_mass):
    baseline = run_episodes(scripted_policy(unit_mass), unit_mass, n_episodes=20, seed=100)
    random = run_episodes(RandomPolicy(unit_mass.action_space), unit_mass, n_episodes=20, seed=100)
    assert baseline.returns.mean() > random.returns.mean() + 20.0
    assert 0.2 <= baseline.successes.mean() <= 0.8  # the estimate's error defeats a fixed-gain open-loop press
    assert (baseline.lengths == 60).mean() >= 0.9  # it rarely trips the force limit


def test_unit_mass_baseline_uses_the_estimate_not_the_true_surface(unit_mass):
    policy = scripted_policy(unit_mass)

    def press(estimate: float) -> float:
        unit_mass.reset(seed=0, options={"surface_position": 0.1, "surface_estimate": estimate})
        for _ in range(60):
            *_, info = unit_mass.step(policy.predict(None)[0])
        return info["contact_force"]

    # On a true estimate the press lands in the 8-12 N band; 1 cm too far adds K* x 1 cm = 3 N; too near, none.
    assert press(0.1) == pytest.approx(10.0, abs=1.0)
    assert press(0.11) == pytest.approx(13.0, abs=1.0)
    assert press(0.06) == 0.0


@pytest.mark.parametrize("stiffness", [100.0, 300.0])
def test_unit_mass_baseline_plans_its_goal_for_the_stiffness_in_force(stiffness):
    # The press aims at estimate + 10 N / K*, K* the gains in force (not the env's default 300 N/m): at a held
    # 100 N/m the goal ends 10 cm past the estimate, at 300 N/m 3.3 cm (exact: the last increments are unclipped).
    env = gym.make(UNIT_MASS, gains="fixed", fixed_gains={"K": stiffness})
    obs, _ = env.reset(seed=3)
    policy = scripted_policy(env)
    for _ in range(60):
        obs, _, terminated, truncated, _ = env.step(policy.predict(obs)[0])
        if terminated or truncated:
            break
    state = env.unwrapped.state
    assert state["goal"] == pytest.approx(state["surface_estimate"] + 10.0 / stiffness, abs=1e-9)
    env.close()


def test_unit_mass_baseline_acts_with_the_fixed_gains_in_every_mode():
    for gains in ("fixed", "variable_kd", "variable_full"):
        env = gym.make(UNIT_MASS, gains=gains)
        env.reset(seed=1)
        fixed = env.unwrapped.layout.fixed
        *_, info = env.step(scripted_policy(env).predict(None)[0])
        assert info["K"] == pytest.approx(fixed.K) and info["M"] == pytest.approx(fixed.M)


# -- fixed gains -------------------------------------------------------------------------------


def test_fixed_gains_wrapper_overwrites_only_the_gain_slices(unit_mass):
    env = FixedGainsWrapper(gym.make(UNIT_MASS, gains="variable_kd"), K=800.0)
    layout = env.unwrapped.layout
    env.reset(seed=0)
    actions = (np.array([0.5, -1.0, 1.0]), np.array([-0.2, 1.0, -1.0]))
    for action in actions:
        changed = env.action(action)
        assert changed[layout.slices["trajectory"]] == pytest.approx(action[layout.slices["trajectory"]])
        assert changed[layout.slices["damping_ratio"]] == pytest.approx(action[layout.slices["damping_ratio"]])
        *_, info = env.step(action)
        assert info["K"] == pytest.approx([800.0])
    assert actions[0][1] == -1.0 and actions[1][1] == 1.0  # the caller's arrays are not modified


def test_fixed_gains_policy_overwrites_a_batch():
    layout = gym.make(UNIT_MASS, gains="variable_full").unwrapped.layout
    inner = RandomPolicy(gym.spaces.Box(-1, 1, (4, layout.size)))
    actions, _ = FixedGainsPolicy(inner, layout, damping_ratio=0.7, M=2.0).predict(np.zeros((4, 10)))
    for action in actions:
        values = layout.gain_values(action)
        assert values["damping_ratio"] == pytest.approx([0.7]) and values["M"] == pytest.approx([2.0])


def test_fixed_gains_errors_are_typed_and_exact():
    env = gym.make(UNIT_MASS, gains="variable_kd")
    with pytest.raises(ValueError, match=r"^M is not part of the action in gains mode 'variable_kd'$"):
        FixedGainsWrapper(env, M=2.0)
    with pytest.raises(ValueError, match=r"^K = 5000 is outside gain_bounds\['K'\] \[10, 3000\] on axis 0$"):
        FixedGainsWrapper(env, K=5000.0)
    with pytest.raises(ValueError, match=r"^give at least one of K, damping_ratio, M to hold$"):
        FixedGainsWrapper(env)


# -- loading agents ----------------------------------------------------------------------------


@pytest.mark.slow
def test_load_a_run_directory_applies_the_saved_normalisation(run_dir):
    agent = policies.load(run_dir)
    assert agent.path.parent == run_dir / "best"
    assert agent.normalizer is not None and agent.normalizer.obs_rms.count > 100
    env = agent.make_env()
    assert env.spec.id == UNIT_MASS and env.unwrapped.layout.mode == "variable_kd"
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs, deterministic=True)
    expected, _ = agent.model.predict(agent.normalizer.normalize_obs(obs), deterministic=True)
    assert action == pytest.approx(expected)
    raw, _ = agent.model.predict(obs, deterministic=True)
    assert not np.allclose(raw, action)  # normalisation matters, so it is really applied
    batch, _ = agent.predict(np.stack([obs, obs]))
    assert batch.shape == (2, 3) and batch[0] == pytest.approx(action)
    final = policies.load(run_dir, snapshot="final")
    assert final.path.parent == run_dir / "final" and final.model.num_timesteps == 1024


@pytest.mark.slow
def test_make_env_keeps_kwargs_and_takes_overrides(tmp_path):
    out = tmp_path / "fixed"
    config = resolve_config(
        UNIT_MASS,
        "ppo",
        gains="fixed",
        steps=256,
        n_envs=1,
        env_kwargs={"surface_noise": 0.0},
        hyperparams={"n_steps": 128, "batch_size": 64, "n_epochs": 1},
        run={"eval_freq": 0, "checkpoint_freq": 0},
    )
    train(config, out, verbose=0)
    agent = policies.load(out, snapshot="final")
    env = agent.make_env()
    assert env.unwrapped.layout.mode == "fixed" and env.unwrapped.surface_noise == 0.0
    assert agent.make_env(surface_noise=0.02).unwrapped.surface_noise == 0.02
    assert agent.env_kwargs == {"surface_noise": 0.0, "gains": "fixed"}


def test_load_errors_are_file_not_found_with_the_path(run_dir, tmp_path):
    with pytest.raises(AgentNotFoundError, match="no shipped agent named 'no-such-agent'") as error:
        policies.load("no-such-agent")
    assert isinstance(error.value, FileNotFoundError) and "no-such-agent does not exist" in str(error.value)

    broken = tmp_path / "broken"
    shutil.copytree(run_dir, broken)
    model = next((broken / "best").glob("*_model.zip"))
    model.unlink()
    with pytest.raises(MissingCheckpointError, match=f"^missing model file: {model}") as error:
        policies.load(broken)
    assert isinstance(error.value, FileNotFoundError)

    shutil.rmtree(broken / "best")
    with pytest.raises(MissingCheckpointError, match=f"the run has no best model: {broken / 'best'}"):
        policies.load(broken)
    with pytest.raises(MissingCheckpointError, match="no config.yaml"):
        policies.load(tmp_path)


@pytest.mark.slow
def test_pretrained_lists_agent_folders(monkeypatch, tmp_path, run_dir):
    from impedance_gym.train.export import export_run

    assert isinstance(policies.pretrained(), list)
    monkeypatch.setattr("impedance_gym.policies.agent.pretrained_root", lambda: tmp_path)
    assert policies.pretrained() == []
    export_run(run_dir, "unit-mass-ppo", dest_root=tmp_path)
    (tmp_path / "not-an-agent").mkdir()
    assert policies.pretrained() == ["unit-mass-ppo"]
    agent = policies.load("unit-mass-ppo")
    assert agent.path == tmp_path / "unit-mass-ppo" / "model.zip"
    obs, _ = agent.make_env().reset(seed=0)
    assert agent.predict(obs)[0] == pytest.approx(policies.load(run_dir).predict(obs)[0])


@pytest.mark.slow
def test_shipped_agents_load_and_act():
    for name in policies.pretrained():
        agent = policies.load(name)
        env = agent.make_env()
        obs, _ = env.reset(seed=0)
        action, _ = agent.predict(obs)
        assert env.action_space.contains(np.asarray(action, dtype=env.action_space.dtype)), (name, action)
        _, _, _, _, info = env.step(action)
        assert not info["sim_unstable"], name
        env.close()


# -- Reach (robosuite; slow to build, so one env) -----------------------------------------------


def test_reach_baseline_follows_the_circle():
    env = gym.make("impedance_gym/Reach-v0", gains="fixed")
    try:
        stats = run_episodes(scripted_policy(env), env, n_episodes=1, seed=0)
        idle = run_episodes(RandomPolicy(gym.spaces.Box(0.0, 0.0, env.action_space.shape)), env, 1, seed=0)
    finally:
        env.close()
    assert stats.lengths[0] == 100
    assert stats.returns[0] > idle.returns[0] + 100.0  # standing still scores about -134
    assert stats.returns[0] > -15.0  # mean tracking error below 7.5 mm (the tracking term is -error / 5 cm)
    assert stats.successes[0]
