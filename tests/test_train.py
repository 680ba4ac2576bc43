"""train/: configuration, runs and their records, SIGKILL and resume, launchers, export, rl-zoo3, learning."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from helpers import RandomPolicy, run_cli

import impedance_gym.policies as policies
from impedance_gym.envs import ENVIRONMENTS, TaskCard, register_task, unregister_task
from impedance_gym.policies.artifacts import algo_class, env_wrappers, read_snapshot
from impedance_gym.train import config as config_module
from impedance_gym.train.algos import algo_kwargs, normalize_kwargs
from impedance_gym.train.config import (
    ALGOS,
    RunSettings,
    default_algo,
    read_config,
    read_hyperparams_file,
    resolve_config,
)
from impedance_gym.train.exceptions import (
    ConfigMismatchError,
    GainsModeError,
    HyperparamsNotFoundError,
    InvalidHyperparamsError,
    MissingCheckpointError,
    NoDefaultAlgoError,
    RunExistsError,
    ThreadSettingsError,
    UnknownAlgoError,
    UnknownEnvError,
)
from impedance_gym.train.export import export_run, plot_learning_curve
from impedance_gym.train.run import resume_config, train
from impedance_gym.train.zoo import zoo_hyperparams

UNIT_MASS = "impedance_gym/UnitMass-v0"
PNG = b"\x89PNG\r\n\x1a\n"
TINY_PPO = {"n_steps": 128, "batch_size": 64, "n_epochs": 1}
QUIET = {"eval_freq": 0, "checkpoint_freq": 0}


def shipped_files() -> list[tuple[str, str]]:
    """(env id, algo) of every hyperparameter YAML shipped."""
    return [
        (row.id, algo)
        for row in ENVIRONMENTS
        for algo in ALGOS
        if (Path(config_module.__file__).parent / config_module.hyperparams_path(row.id, algo)).is_file()
    ]


# -- configuration -----------------------------------------------------------------------------


def test_unit_mass_and_reach_ship_every_algo():
    # every SB3 (torch) algorithm; sbx's ship for issue 24's tasks (tests/test_sbx.py)
    torch_algos = [algo for algo in ALGOS if not algo.startswith("sbx_")]
    assert torch_algos == ["ppo", "sac", "td3"]
    wanted = {(env, algo) for env in (UNIT_MASS, "impedance_gym/Reach-v0") for algo in torch_algos}
    assert wanted <= set(shipped_files())


@pytest.mark.parametrize(("env_id", "algo"), shipped_files())
def test_every_shipped_yaml_builds_its_algorithm(env_id, algo):
    hyperparams, run, location = read_hyperparams_file(env_id, algo)
    assert location.endswith(f"hyperparams/{env_id.split('/')[1]}/{algo}.yml")
    RunSettings.from_mapping(run, location)
    # The algorithm accepts every key (built on UnitMass's spaces: building a robosuite env here is too slow).
    env = gym.make(UNIT_MASS)
    kwargs = algo_kwargs(
        {**hyperparams, **({"buffer_size": 1000} if "buffer_size" in hyperparams else {})}, env.action_space
    )
    model = algo_class(algo)(env=env, device="cpu", **kwargs)
    assert model.num_timesteps == 0
    assert normalize_kwargs(hyperparams) is None or isinstance(normalize_kwargs(hyperparams), dict)


def test_resolve_config_applies_overrides_and_the_gains_mode():
    config = resolve_config(
        UNIT_MASS,
        "PPO",
        gains="fixed",
        seed=4,
        steps=5000,
        n_envs=3,
        env_kwargs={"surface_noise": 0.02},
        hyperparams={"n_steps": 64},
        run={"eval_freq": 100},
    )
    assert (config.algo, config.gains, config.seed, config.steps, config.n_envs) == ("ppo", "fixed", 4, 5000, 3)
    assert config.env_kwargs == {"surface_noise": 0.02, "gains": "fixed"}
    assert config.hyperparams["n_steps"] == 64 and config.hyperparams["n_timesteps"] == 5000
    assert config.hyperparams["n_envs"] == 3 and config.hyperparams["env_kwargs"] == config.env_kwargs
    assert config.run.eval_freq == 100 and config.run.checkpoint_freq == 20000  # the rest from the YAML
    defaults = resolve_config(UNIT_MASS, "ppo")
    assert defaults.steps == 100_000 and defaults.n_envs == 16 and defaults.gains == "variable_kd"
    assert defaults.run.vec_env == "vector"


def test_bad_input_raises_typed_errors_with_exact_messages(monkeypatch):
    with pytest.raises(UnknownEnvError, match=r"^unknown env id 'impedance_gym/Nope-v0'; impedance_gym registers \["):
        resolve_config("impedance_gym/Nope-v0", "ppo")
    known = r"\['ppo', 'sac', 'sbx_crossq', 'sbx_sac', 'td3'\]"
    with pytest.raises(UnknownAlgoError, match=rf"^unknown algo 'a2c'; choose one of {known}$"):
        resolve_config(UNIT_MASS, "a2c")
    with pytest.raises(
        GainsModeError,
        match=r"^gains must be one of \['fixed', 'variable_k', 'variable_kd', "
        r"'variable_full'\], got 'stiff'$",
    ):
        resolve_config(UNIT_MASS, "ppo", gains="stiff")
    with pytest.raises(InvalidHyperparamsError, match=r"unknown run settings \['eval_every'\]"):
        resolve_config(UNIT_MASS, "ppo", run={"eval_every": 10})
    with pytest.raises(InvalidHyperparamsError, match=r"^steps must be an integer >= 1, got 0$"):
        resolve_config(UNIT_MASS, "ppo", steps=0)
    # An env registered without a YAML for this algorithm (as a new task is before its author adds one).
    register_task(TaskCard("impedance_gym/NoYaml-v0", "impedance_gym.envs.unit_mass_v0:UnitMassEnv", 10, "numpy"))
    try:
        with pytest.raises(
            HyperparamsNotFoundError,
            match=r"^no hyperparameters for sac on impedance_gym/NoYaml-v0: "
            r"looked for .*hyperparams/NoYaml-v0/sac\.yml$",
        ) as error:
            resolve_config("impedance_gym/NoYaml-v0", "sac")
    finally:
        unregister_task("impedance_gym/NoYaml-v0")
    assert isinstance(error.value, FileNotFoundError)


CONTACT_TASKS = ("impedance_gym/PegInHole-v0", "impedance_gym/Wipe-v0", "impedance_gym/Door-v0")


DEFAULT_PPO = (
    UNIT_MASS,
    "impedance_gym/UnitMass-v1",
    *CONTACT_TASKS,
    "impedance_gym/PegInHole-v1",
    "impedance_gym/Wipe-v1",
)


@pytest.mark.parametrize(("env_id", "algo"), [(task, "ppo") for task in DEFAULT_PPO])
def test_each_task_has_one_default_algorithm_and_a_config_without_algo_uses_it(env_id, algo):
    assert default_algo(env_id) == algo
    config = resolve_config(env_id)
    assert config.algo == algo and config.hyperparams_file.endswith(f"{env_id.split('/')[1]}/{algo}.yml")
    if "UnitMass" in env_id:  # the numpy-batched VectorEnv, learning from scratch
        assert config.run.vec_env == "vector"
    else:  # the robosuite agents learn residually on the scripted baseline
        assert "impedance_gym.policies.ResidualWrapper" in str(config.hyperparams["env_wrapper"])
    if env_id.endswith("-v1") and "UnitMass" not in env_id:  # the zero gain action at the env's fixed gains
        assert "'gain_origin': 'fixed'" in str(config.hyperparams["env_wrapper"])  # (issue 13's like start)
    if env_id.endswith("Wipe-v1"):  # the measured smaller exploration noise on the fragile table
        assert "log_std_init=-3.0" in config.hyperparams["policy_kwargs"]


def _yaml_folder(tmp_path, files):
    folder = tmp_path / "hyperparams" / "UnitMass-v0"
    folder.mkdir(parents=True)
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder


def test_no_default_or_two_defaults_are_typed_errors(monkeypatch, tmp_path):
    entry = "hyperparams: {n_timesteps: 10, policy: MlpPolicy}\n"
    folder = _yaml_folder(tmp_path, {"ppo.yml": entry, "sac.yml": entry})
    monkeypatch.setattr(config_module, "hyperparams_folder", lambda env_id: folder)
    with pytest.raises(
        NoDefaultAlgoError,
        match=rf"^no default algorithm for {UNIT_MASS}: no YAML in {folder} says 'default: true' "
        r"\(files: \['ppo.yml', 'sac.yml'\]\); pass --algo$",
    ) as error:
        resolve_config(UNIT_MASS)
    assert isinstance(error.value, ValueError)
    (folder / "ppo.yml").write_text("default: true\n" + entry)
    (folder / "sac.yml").write_text("default: true\n" + entry)
    with pytest.raises(
        InvalidHyperparamsError, match=r"several files say 'default: true': \['ppo', 'sac'\]; exactly one may$"
    ):
        default_algo(UNIT_MASS)
    (folder / "sac.yml").write_text("default: yes please\n" + entry)
    with pytest.raises(InvalidHyperparamsError, match=r"sac.yml: default must be true or false, got 'yes please'$"):
        default_algo(UNIT_MASS)


def test_thread_settings_that_cannot_be_honoured_are_a_typed_error(monkeypatch):
    monkeypatch.setattr(config_module, "available_cpus", lambda: 2)
    with pytest.raises(
        ThreadSettingsError, match=r"^torch_threads=3 cannot be honoured: this process may run on 2 CPUs$"
    ) as error:
        resolve_config(UNIT_MASS, run={"torch_threads": 3})
    assert isinstance(error.value, ValueError)
    assert resolve_config(UNIT_MASS, run={"torch_threads": 2}).run.torch_threads == 2


def test_bad_algo_default_or_threads_fail_before_any_env_is_built(monkeypatch, tmp_path, capsys):
    from impedance_gym.cli import main

    def no_env(*args, **kwargs):
        raise AssertionError("an env was built")

    monkeypatch.setattr(gym, "make", no_env)
    monkeypatch.setattr(gym, "make_vec", no_env)
    monkeypatch.setattr(config_module, "available_cpus", lambda: 2)
    entry = "hyperparams: {n_timesteps: 10, policy: MlpPolicy}\n"
    folder = _yaml_folder(tmp_path, {"ppo.yml": entry})
    cases = [
        (
            ["--env", UNIT_MASS, "--algo", "dqn"],
            "unknown algo 'dqn'; choose one of ['ppo', 'sac', 'sbx_crossq', 'sbx_sac', 'td3']",
        ),
        (
            ["--env", UNIT_MASS, "--torch-threads", "8"],
            "torch_threads=8 cannot be honoured: this process may run on 2 CPUs",
        ),
        (["--env", UNIT_MASS, "--seeds", "0", "1", "--algo", "dqn"], "unknown algo 'dqn'"),
        (
            ["--env", "impedance_gym/Door-v0", "--processes", "3"],  # its default is vec_env sharded
            "processes=3 cannot be honoured: this process may run on 2 CPUs",
        ),
        (
            ["--env", "impedance_gym/Door-v0", "--n-envs", "1"],
            "vec_env 'sharded' with processes=2 needs n_envs >= processes, got 1",
        ),
    ]
    for args, message in cases:
        assert main(["train", *args, "--out", str(tmp_path / "run")]) == 2, args
        err = capsys.readouterr().err
        assert err.startswith("impedance-gym train: error: ") and message in err, (args, err)
    saved = resolve_config(UNIT_MASS, run={"torch_threads": 2})
    monkeypatch.setattr(config_module, "hyperparams_folder", lambda env_id: folder)
    assert main(["train", "--env", UNIT_MASS, "--out", str(tmp_path / "run")]) == 2
    assert "no default algorithm for impedance_gym/UnitMass-v0" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
    # train() checks the threads of a saved configuration too (it may come from a bigger machine).
    monkeypatch.setattr(config_module, "available_cpus", lambda: 1)
    with pytest.raises(ThreadSettingsError):
        train(saved, tmp_path / "saved", verbose=0)
    assert not (tmp_path / "saved").exists()


def test_vector_vec_env_needs_a_vector_entry_point_and_no_env_wrapper():
    with pytest.raises(
        InvalidHyperparamsError,
        match=r"vec_env 'vector' needs a vector entry point, and impedance_gym/Reach-v0 has none$",
    ):
        resolve_config("impedance_gym/Reach-v0", "ppo", run={"vec_env": "vector"})
    with pytest.raises(InvalidHyperparamsError, match=r"vec_env 'vector' cannot apply env_wrapper"):
        resolve_config(
            UNIT_MASS, "ppo", hyperparams={"env_wrapper": "gymnasium.wrappers.ClipAction"}, run={"vec_env": "vector"}
        )


@pytest.mark.slow  # a learning run: the slow tier (make test-all)
def test_unit_mass_trains_on_its_batched_vector_env(tmp_path):
    run = {"eval_freq": 1024, "n_eval_episodes": 2, "checkpoint_freq": 0}
    config = resolve_config(UNIT_MASS, steps=2048, hyperparams={"n_epochs": 1}, run=run)
    assert config.run.vec_env == "vector" and config.n_envs == 16
    result = train(config, tmp_path / "vector", verbose=0)
    assert result.timesteps == 2048
    with np.load(tmp_path / "vector" / "eval" / "evaluations.npz") as data:  # VecNormalize synced to the eval env
        assert data["timesteps"].tolist() == [1024, 2048]
    lines = (tmp_path / "vector" / "monitor" / "vector.monitor.csv").read_text().splitlines()
    assert lines[1] == "r,l,t,is_success"
    episodes = [line.split(",") for line in lines[2:]]
    assert len(episodes) >= 16 and all(1 <= int(length) <= 60 for _, length, *_ in episodes)


def test_rl_zoo_keys_are_read_as_rl_zoo_reads_them():
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.utils import LinearSchedule

    space = gym.spaces.Box(-1, 1, (3,))
    kwargs = algo_kwargs(
        {
            "policy": "MlpPolicy",
            "n_timesteps": 10,
            "normalize": True,
            "learning_rate": "lin_0.001",
            "train_freq": [1, "episode"],
            "policy_kwargs": "dict(net_arch=[8], activation_fn=nn.Tanh)",
            "noise_type": "normal",
            "noise_std": 0.2,
            "gamma": 0.9,
        },
        space,
    )
    assert set(kwargs) == {"policy", "learning_rate", "train_freq", "policy_kwargs", "action_noise", "gamma"}
    assert isinstance(kwargs["learning_rate"], LinearSchedule) and kwargs["learning_rate"](0.5) == pytest.approx(5e-4)
    assert kwargs["train_freq"] == (1, "episode")
    import torch

    assert kwargs["policy_kwargs"] == {"net_arch": [8], "activation_fn": torch.nn.Tanh}
    assert isinstance(kwargs["action_noise"], NormalActionNoise)
    assert normalize_kwargs({"normalize": "dict(norm_reward=False)", "gamma": 0.9}) == {
        "norm_reward": False,
        "gamma": 0.9,
    }
    wrappers = env_wrappers({"env_wrapper": [{"impedance_gym.policies.FixedGainsWrapper": {"K": 500.0}}]})
    assert wrappers == [(policies.FixedGainsWrapper, {"K": 500.0})]
    with pytest.raises(InvalidHyperparamsError, match=r"^cannot import 'impedance_gym.nope.Wrapper'"):
        env_wrappers({"env_wrapper": "impedance_gym.nope.Wrapper"})


def test_zoo_modules_serve_the_same_entries():
    from impedance_gym.train import zoo_ppo, zoo_sac, zoo_td3

    for algo, module in (("ppo", zoo_ppo), ("sac", zoo_sac), ("td3", zoo_td3)):
        assert module.hyperparams == zoo_hyperparams(algo)
        assert set(module.hyperparams) == {env for env, a in shipped_files() if a == algo}
        for env_id, entry in module.hyperparams.items():
            assert entry == read_hyperparams_file(env_id, algo)[0]


# -- one run -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "ppo"
    config = resolve_config(  # SubprocVecEnv on purpose (UnitMass's YAML says dummy)
        UNIT_MASS,
        "ppo",
        seed=7,
        steps=1024,
        n_envs=2,
        hyperparams=TINY_PPO,
        run={"eval_freq": 256, "n_eval_episodes": 2, "checkpoint_freq": 256, "vec_env": "subproc"},
    )
    result = train(config, out, command="impedance-gym train --test", verbose=0)
    return config, result


@pytest.mark.slow
def test_a_run_records_its_configuration_commit_and_versions(finished_run):
    config, result = finished_run
    out = result.out
    assert result.timesteps == 1024 and result.resumed_from is None and result.steps_per_second > 0
    assert read_config(out / "config.yaml") == config
    assert (out / "command.txt").read_text() == "impedance-gym train --test\n"
    (record,) = json.loads((out / "provenance.json").read_text())
    assert record["command"] == "impedance-gym train --test"
    assert record["git"]["commit"] is None or len(record["git"]["commit"]) == 40
    for package in ("impedance_gym", "stable_baselines3", "torch", "gymnasium", "numpy", "mujoco"):
        assert record["packages"][package], package


@pytest.mark.slow
def test_a_run_writes_checkpoints_evaluations_best_final_tensorboard_and_monitors(finished_run):
    _, result = finished_run
    out = result.out
    latest = json.loads((out / "checkpoints" / "snapshot.json").read_text())
    assert latest["timesteps"] == 1024 and set(latest["files"]) == {"model", "vecnormalize"}
    assert len(list((out / "checkpoints").glob("*_model.zip"))) == 2  # keep_checkpoints
    with np.load(out / "eval" / "evaluations.npz") as data:
        assert data["timesteps"].tolist() == [256, 512, 768, 1024]
        assert data["results"].shape == (4, 2) and data["successes"].shape == (4, 2)
        best = int(data["timesteps"][np.argmax(data["results"].mean(axis=1))])
    assert json.loads((out / "best" / "snapshot.json").read_text())["timesteps"] == best
    assert json.loads((out / "final" / "snapshot.json").read_text())["timesteps"] == 1024
    assert list((out / "tb").glob("PPO_1/events.out.tfevents.*"))
    monitors = sorted((out / "monitor").glob("*.monitor.csv"))
    assert len(monitors) == 2 and "is_success" in monitors[0].read_text().splitlines()[1]


@pytest.mark.slow
def test_training_envs_are_subprocesses_or_not_as_configured():
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    from impedance_gym.train.envs import make_eval_env, make_training_env
    from impedance_gym.train.sharded_vec_env import ShardedVecEnv

    for vec_env, kind in (("subproc", SubprocVecEnv), ("dummy", DummyVecEnv), ("sharded", ShardedVecEnv)):
        config = resolve_config(UNIT_MASS, "ppo", n_envs=2, run={"vec_env": vec_env})
        venv = make_training_env(config, None)
        try:
            assert isinstance(venv, VecNormalize) and isinstance(venv.venv.venv, kind) and venv.num_envs == 2
        finally:
            venv.close()
    eval_env = make_eval_env(config)
    assert isinstance(eval_env, VecNormalize) and not eval_env.training and not eval_env.norm_reward
    with pytest.raises(
        InvalidHyperparamsError,
        match=r"^run setting vec_env must be one of \['subproc', 'dummy', 'sharded', 'vector'\]",
    ):
        resolve_config(UNIT_MASS, "ppo", run={"vec_env": "threads"})


@pytest.mark.slow
def test_a_second_run_into_the_same_directory_is_refused(finished_run):
    config, result = finished_run
    with pytest.raises(RunExistsError, match="already holds a run"):
        train(config, result.out, verbose=0)


@pytest.mark.slow
def test_resume_needs_a_checkpoint_and_matching_options(tmp_path, finished_run):
    config, result = finished_run
    with pytest.raises(MissingCheckpointError, match=f"^cannot resume: no run configuration: {tmp_path}"):
        resume_config(tmp_path)
    out = tmp_path / "no-checkpoints"
    train(config.replace(steps=256, run=RunSettings(**QUIET)), out, verbose=0)
    with pytest.raises(MissingCheckpointError, match="^cannot resume: no checkpoint: .*checkpoints/snapshot.json"):
        train(resume_config(out), out, resume=True, verbose=0)
    with pytest.raises(ConfigMismatchError, match=r"--resume: seed=1 differs from the run's seed=7"):
        resume_config(result.out, seed=1)


def test_a_hyperparameter_the_algorithm_rejects_leaves_no_run(tmp_path):
    config = resolve_config(UNIT_MASS, "ppo", steps=64, hyperparams={"bogus": 1}, run=QUIET)
    with pytest.raises(InvalidHyperparamsError, match=r"ppo rejects a hyperparameter .*'bogus'"):
        train(config, tmp_path / "bad", verbose=0)
    assert not (tmp_path / "bad").exists()


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_checkpoints_carry_the_replay_buffer_and_resume(tmp_path, algo):
    out = tmp_path / algo
    config = resolve_config(
        UNIT_MASS,
        algo,
        steps=300,
        n_envs=1,
        hyperparams={"learning_starts": 50, "batch_size": 32, "policy_kwargs": "dict(net_arch=[16])"},
        run={"eval_freq": 0, "checkpoint_freq": 200},
    )
    train(config, out, verbose=0)
    latest = json.loads((out / "checkpoints" / "snapshot.json").read_text())
    assert latest["timesteps"] == 300 and "replay_buffer" in latest["files"]
    result = train(resume_config(out, steps=400), out, resume=True, verbose=0)
    assert result.resumed_from == 300 and result.timesteps == 400
    model = algo_class(algo).load(
        out / "final" / json.loads((out / "final" / "snapshot.json").read_text())["files"]["model"]
    )
    assert model.num_timesteps == 400


# -- the command line --------------------------------------------------------------------------


def test_cli_bad_input_fails_with_exit_2_and_one_clear_line(tmp_path, capsys):
    from impedance_gym.cli import main

    cases = [
        (["--env", "impedance_gym/Nope-v0", "--algo", "ppo"], "unknown env id 'impedance_gym/Nope-v0'"),
        (["--env", UNIT_MASS, "--algo", "a2c"], "unknown algo 'a2c'"),
        (["--env", UNIT_MASS, "--algo", "ppo", "--gains", "stiff"], "gains must be one of"),
        (["--resume"], f"cannot resume: no run configuration: {tmp_path}/config.yaml does not exist"),
        ([], "--env is required (unless --resume or --export)"),
        (["--export", "x"], f"not a run directory (no config.yaml): {tmp_path}/config.yaml does not exist"),
    ]
    for args, message in cases:
        assert main(["train", *args, "--out", str(tmp_path)]) == 2, args
        err = capsys.readouterr().err
        assert err.startswith("impedance-gym train: error: ") and message in err, (args, err)


@pytest.mark.slow
def test_sigkill_loses_at_most_one_checkpoint_interval_and_resume_completes(tmp_path):
    out = tmp_path / "killed"
    every, total = 1000, 6000
    args = [
        "train",
        "--env",
        UNIT_MASS,
        "--algo",
        "ppo",
        "--steps",
        str(total),
        "--n-envs",
        "1",
        "--vec-env",
        "dummy",  # one Monitor file per env, which the test counts
        "--seed",
        "2",
        "--hyperparams",
        "n_steps=256",
        "batch_size=64",
        "n_epochs=2",
        "--checkpoint-freq",
        str(every),
        "--eval-freq",
        "1500",
        "--n-eval-episodes",
        "2",
        "--out",
        str(out),
    ]
    process = subprocess.Popen(
        [sys.executable, "-m", "impedance_gym.cli", *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    pointer = out / "checkpoints" / "snapshot.json"
    deadline = time.monotonic() + 240
    while not pointer.is_file() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert process.poll() is None, process.stdout.read()
    # Let it run past the first checkpoint, but not to the end.
    while sum(1 for _ in open(out / "monitor" / "env0.monitor.csv")) - 2 < 1200 / 60 and time.monotonic() < deadline:
        time.sleep(0.05)
    os.kill(process.pid, signal.SIGKILL)
    process.wait(timeout=30)
    assert process.returncode == -signal.SIGKILL
    reached = 60 * (sum(1 for _ in open(out / "monitor" / "env0.monitor.csv")) - 2)  # steps of whole episodes
    saved = json.loads(pointer.read_text())["timesteps"]
    assert 1000 <= saved < total and saved % every == 0
    assert reached - saved <= every  # at most one checkpoint interval is lost

    resumed = run_cli("train", "--resume", "--out", str(out), timeout=300)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert f"resuming from {saved} steps, {total} steps in total" in resumed.stdout
    expected = saved + -(-(total - saved) // 256) * 256  # PPO collects whole rollouts of n_steps = 256
    assert f"done: {expected} steps" in resumed.stdout
    final = json.loads((out / "final" / "snapshot.json").read_text())
    model = algo_class("ppo").load(out / "final" / final["files"]["model"])
    assert final["timesteps"] == model.num_timesteps == expected
    with np.load(out / "eval" / "evaluations.npz") as data:
        assert data["timesteps"].tolist() == [1500, 3000, 4500, 6000]  # the history continues, nothing twice
    assert (out / "command.txt").read_text().splitlines()[1] == f"impedance-gym train --out {out} --resume"
    assert len(json.loads((out / "provenance.json").read_text())) == 2


@pytest.mark.slow
def test_cli_reach_smoke_run(tmp_path):
    out = tmp_path / "reach"
    result = run_cli(
        "train",
        "--env",
        "impedance_gym/Reach-v0",
        "--algo",
        "sac",
        "--steps",
        "40",
        "--n-envs",
        "1",
        "--hyperparams",
        "learning_starts=20",
        "batch_size=16",
        "buffer_size=1000",
        "--eval-freq",
        "0",
        "--checkpoint-freq",
        "0",
        "--out",
        str(out),
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "done: 40 steps" in result.stdout
    agent = policies.load(out, snapshot="final")
    env = agent.make_env()
    try:
        obs, _ = env.reset(seed=0)
        assert env.spec.id == "impedance_gym/Reach-v0" and agent.predict(obs)[0].shape == env.action_space.shape
    finally:
        env.close()


# -- many runs ---------------------------------------------------------------------------------


def _launch_args(out: Path) -> list[str]:
    return [
        "train",
        "--env",
        UNIT_MASS,
        "--algo",
        "ppo",
        "--steps",
        "128",
        "--n-envs",
        "1",
        "--hyperparams",
        *(f"{k}={v}" for k, v in TINY_PPO.items()),
        "--eval-freq",
        "0",
        "--checkpoint-freq",
        "0",
        "--out",
        str(out),
    ]


@pytest.mark.slow
def test_local_launcher_runs_one_job_per_seed_and_gains_mode(tmp_path):
    out = tmp_path / "grid"
    result = run_cli(*_launch_args(out), "--seeds", "0", "1", "--gains", "fixed", "variable_kd", "--max-parallel", "2")
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads((out / "jobs.json").read_text())
    assert [job["name"] for job in summary] == ["fixed_seed0", "fixed_seed1", "variable_kd_seed0", "variable_kd_seed1"]
    for job in summary:
        assert job["returncode"] == 0
        config = read_config(Path(job["out"]) / "config.yaml")
        assert f"{config.gains}_seed{config.seed}" == job["name"]
        assert (Path(job["out"]) / "final" / "snapshot.json").is_file()
        assert (Path(job["out"]) / "command.txt").read_text().strip() == job["command"]


@pytest.mark.slow
def test_local_launcher_reports_failed_jobs(tmp_path):
    out = tmp_path / "grid"
    (out / "fixed_seed1").mkdir(parents=True)
    (out / "fixed_seed1" / "config.yaml").write_text("a run was here\n")  # the job refuses to overwrite it
    result = run_cli(*_launch_args(out), "--seeds", "0", "1", "--gains", "fixed")
    assert result.returncode == 1
    assert "fixed_seed0: ok" in result.stdout and "fixed_seed1: FAILED (exit 2" in result.stdout
    assert "already holds a run" in (out / "fixed_seed1" / "train.log").read_text()


@pytest.mark.slow
def test_ray_launcher_on_a_local_instance(tmp_path):
    if os.environ.get("IMPEDANCE_GYM_REQUIRE_RAY"):  # the slow tier (make test-slow) installs the extra
        import ray
    else:
        ray = pytest.importorskip("ray", reason="ray is not installed (it is the optional 'ray' extra)")
    import argparse

    from impedance_gym.cli import build_parser
    from impedance_gym.train.command import expand_jobs
    from impedance_gym.train.launcher import RayLauncher

    args = build_parser().parse_args([*_launch_args(tmp_path), "--seeds", "3", "4"])
    assert isinstance(args, argparse.Namespace)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        results = RayLauncher().run(expand_jobs(args))
    finally:
        ray.shutdown()
    assert [(r.job.name, r.returncode) for r in results] == [("variable_kd_seed3", 0), ("variable_kd_seed4", 0)]
    for r in results:
        assert read_config(r.job.out / "config.yaml").seed == int(r.job.name[-1])
        assert json.loads((r.job.out / "final" / "snapshot.json").read_text())["timesteps"] == 128


# -- export ------------------------------------------------------------------------------------


@pytest.mark.slow
def test_export_ships_model_config_command_and_learning_curve(tmp_path, finished_run):
    config, result = finished_run
    dest = export_run(result.out, "unit-mass-test", dest_root=tmp_path)
    assert dest == tmp_path / "unit-mass-test"
    assert sorted(p.name for p in dest.iterdir()) == [
        "agent.json",
        "command.txt",
        "config.yaml",
        "learning_curve.png",
        "model.zip",
        "provenance.json",
        "vecnormalize.pkl",
    ]
    assert (dest / "learning_curve.png").read_bytes()[:8] == PNG
    assert (dest / "model.zip").stat().st_size < 1_000_000
    # the shipped zip acts exactly like the run's best snapshot, without the optimisers' moments
    best = result.out / "best" / read_snapshot(result.out / "best")["files"]["model"]
    original, shipped = algo_class("ppo").load(best), algo_class("ppo").load(dest / "model.zip")
    observations = np.random.default_rng(0).normal(size=(16, *original.observation_space.shape)).astype(np.float32)
    np.testing.assert_array_equal(original.predict(observations, deterministic=True)[0],
                                  shipped.predict(observations, deterministic=True)[0])  # fmt: skip
    assert not shipped.policy.optimizer.state and original.policy.optimizer.state
    assert (dest / "model.zip").stat().st_size < best.stat().st_size
    meta = json.loads((dest / "agent.json").read_text())
    assert meta["snapshot"] == "best" and meta["env_id"] == UNIT_MASS and meta["algo"] == "ppo"
    assert yaml.safe_load((dest / "config.yaml").read_text()) == config.to_dict()
    with pytest.raises(FileExistsError, match="pass overwrite=True"):
        export_run(result.out, "unit-mass-test", dest_root=tmp_path)
    export_run(result.out, "unit-mass-test", dest_root=tmp_path, snapshot="final", overwrite=True)
    final = json.loads((dest / "agent.json").read_text())
    assert final["timesteps"] == 1024
    # A final snapshot has no evaluation of its own: its score is the run's last training evaluation.
    evaluations = np.load(result.out / "eval" / "evaluations.npz")
    assert final["mean_reward"] == pytest.approx(float(evaluations["results"][-1].mean()))
    assert final["mean_reward_at"] == int(evaluations["timesteps"][-1])


@pytest.mark.slow
def test_cli_export_and_the_curve_from_monitor_logs_alone(tmp_path, finished_run):
    _, result = finished_run
    done = run_cli("train", "--export", "agent-a", "--out", str(result.out), "--export-to", str(tmp_path), timeout=60)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "agent-a" / "model.zip").is_file()
    bad = run_cli("train", "--export", "../escape", "--out", str(result.out), "--export-to", str(tmp_path), timeout=60)
    assert bad.returncode == 2 and "agent name must be" in bad.stderr
    png = plot_learning_curve(result.out, tmp_path / "curve.png")
    assert png.read_bytes()[:8] == PNG


# -- rl-zoo3 -----------------------------------------------------------------------------------


@pytest.mark.slow
def test_rl_zoo3_trains_with_the_shipped_hyperparameters(tmp_path):
    pytest.importorskip("rl_zoo3", reason="rl-zoo3 is not installed (it is the optional 'zoo' extra)")
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "rl_zoo3.train",
            "--gym-packages",
            "impedance_gym",
            "--env",
            UNIT_MASS,
            "--algo",
            "ppo",
            "--conf-file",
            "impedance_gym.train.zoo_ppo",
            "-n",
            "256",
            "--eval-freq",
            "-1",
            "--log-folder",
            str(tmp_path),
            "--seed",
            "0",
            "-params",
            "n_steps:128",
            "n_envs:2",
            "batch_size:64",
            "n_epochs:1",
            "--env-kwargs",
            "gains:'fixed'",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    (saved,) = tmp_path.glob("ppo/impedance_gym-UnitMass-v0_1/impedance_gym-UnitMass-v0.zip")
    model = algo_class("ppo").load(saved)
    assert model.num_timesteps == 256 and model.action_space.shape == (1,)  # gains='fixed': trajectory only


# -- learning ----------------------------------------------------------------------------------

LEARNING_STEPS = 50_000
MARGIN_OVER_BASELINE = 5.0  # return; the baseline scores about 41 and the learned policy about 52 (seeds 0-2)
MARGIN_OVER_RANDOM = 50.0  # return; random actions score about -28
SUCCESS_GAIN = 0.1  # success rate; the baseline succeeds in about 45 % of the episodes, the learned policy in 56-100 %


@pytest.mark.slow
def test_ppo_on_unit_mass_beats_random_and_the_scripted_fixed_gain_baseline(tmp_path):
    """The default config (PPO on the batched VectorEnv, 16 bodies) with variable K and zeta, 50k steps,
    against the baseline on 50 unseen episodes.

    The baseline presses open-loop on the surface estimate with the fixed gains, so the estimate's error
    (1 cm, 3 N at K* = 300 N/m) decides its force; the agent sees the force and corrects it.
    """
    config = resolve_config(
        UNIT_MASS,
        seed=0,
        steps=LEARNING_STEPS,
        run={"eval_freq": 10_000, "n_eval_episodes": 20, "checkpoint_freq": 0},
    )
    assert config.algo == "ppo" and config.run.vec_env == "vector"
    began = time.perf_counter()
    result = train(config, tmp_path / "learn", verbose=0)
    agent = policies.load(result.out)  # the best model by the evaluation callback
    env = agent.make_env()
    learned = policies.run_episodes(agent, env, n_episodes=50, seed=10_000)
    baseline = policies.run_episodes(policies.scripted_policy(env), env, n_episodes=50, seed=10_000)
    random = policies.run_episodes(RandomPolicy(env.action_space), env, n_episodes=50, seed=10_000)
    report = (
        f"{time.perf_counter() - began:.0f} s ({result.steps_per_second:.0f} steps/s): return / success "
        f"learned {learned.returns.mean():.1f} / {learned.successes.mean():.2f}, "
        f"baseline {baseline.returns.mean():.1f} / {baseline.successes.mean():.2f}, "
        f"random {random.returns.mean():.1f} / {random.successes.mean():.2f}"
    )
    print(report)
    assert learned.returns.mean() >= baseline.returns.mean() + MARGIN_OVER_BASELINE, report
    assert learned.returns.mean() >= random.returns.mean() + MARGIN_OVER_RANDOM, report
    assert learned.successes.mean() >= baseline.successes.mean() + SUCCESS_GAIN, report


@pytest.mark.slow
def test_training_evaluation_uses_the_rollout_loop_and_meets_the_same_episodes(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import DummyVecEnv

    from impedance_gym.policies import rollout
    from impedance_gym.train.callbacks import EvaluationCallback

    env_id = "impedance_gym/UnitMass-v0"
    model = PPO("MlpPolicy", DummyVecEnv([lambda: gym.make(env_id)]), n_steps=64, seed=0, device="cpu")
    model.set_logger(configure(None, []))
    callback = EvaluationCallback(
        DummyVecEnv([lambda: gym.make(env_id)]), 64, 3, tmp_path / "evaluations.npz", tmp_path / "best", seed=7,
        verbose=0,
    )  # fmt: skip
    callback.init_callback(model)
    first, second = callback.evaluate(), callback.evaluate()
    expected = rollout(model, gym.make(env_id), [7], 3)  # episodes 7000, 7001, 7002 of the loop's rule
    assert first == second == pytest.approx(np.mean([r.episode_return for r in expected]), rel=1e-9)
    assert callback.successes == [[r.is_success for r in expected]] * 2
    with pytest.raises(ValueError, match="eval_env must be a DummyVecEnv of one env"):
        EvaluationCallback(DummyVecEnv([lambda: gym.make(env_id)] * 2), 64, 1, tmp_path / "e.npz", tmp_path / "b")


def test_a_resumed_campaign_skips_finished_runs_and_continues_partial_ones(tmp_path):
    from impedance_gym.cli import build_parser
    from impedance_gym.train.command import expand_jobs, run_state

    for name, folders in (("fixed_seed0", ("final", "checkpoints")), ("fixed_seed1", ("checkpoints",))):
        for folder in folders:
            (tmp_path / name / folder).mkdir(parents=True)
            (tmp_path / name / folder / "snapshot.json").write_text('{"timesteps": 1}')
    assert [run_state(tmp_path / f"fixed_seed{s}") for s in (0, 1, 2)] == ["finished", "partial", "new"]
    args = build_parser().parse_args(
        [*_launch_args(tmp_path), "--seeds", "0", "1", "2", "--gains", "fixed", "--resume"]
    )
    jobs = {job.name: job.argv for job in expand_jobs(args)}
    assert list(jobs) == ["fixed_seed1", "fixed_seed2"]  # seed 0 has its final model
    assert "--resume" in jobs["fixed_seed1"] and "--resume" not in jobs["fixed_seed2"]
    # A continued run takes its saved config.yaml: only the options --resume accepts are passed on.
    assert "--eval-freq" not in jobs["fixed_seed1"] and "--eval-freq" in jobs["fixed_seed2"]
    fresh = build_parser().parse_args([*_launch_args(tmp_path), "--seeds", "0", "1", "--gains", "fixed"])
    assert [job.name for job in expand_jobs(fresh)] == ["fixed_seed0", "fixed_seed1"]  # without --resume: all
