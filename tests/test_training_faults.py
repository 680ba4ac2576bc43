"""Training survives faults (issue 6): an episode that goes unstable ends with its flag, and training carries on.

:class:`FaultInjector` corrupts the base env's state just before chosen steps, so the env's own divergence
handling has to fire: NaN joint velocities for a robosuite env (``data.qvel[:] = nan``), a runaway velocity
beyond ``DIVERGED_VELOCITY`` for UnitMass. Short SB3 trainings (PPO and SAC directly, and PPO / SAC through
:func:`impedance_gym.train.run.train`) must then complete, every injected step must end its episode with
``sim_unstable=True`` and ``terminated=True`` (not truncated, not raised), no other step may be unstable, the
episodes after a fault must be normal (finite observations, a full time-limited episode), and the policy's
parameters must stay finite.
"""

from __future__ import annotations

import sys
import types
from collections.abc import Iterable
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

import impedance_gym  # noqa: F401  (registers the ids)
from impedance_gym.envs import ENVIRONMENTS
from impedance_gym.envs.unit_mass_v0 import DIVERGED_VELOCITY
from impedance_gym.policies.artifacts import read_snapshot
from impedance_gym.train.config import resolve_config
from impedance_gym.train.run import train

UNIT_MASS = "impedance_gym/UnitMass-v0"
ROBOSUITE_ENV = "impedance_gym/PegInHole-v0"  # terminates only on divergence: every other end is the time limit
ENV_KWARGS = {UNIT_MASS: {"terminate_on_force_limit": False}}
"""UnitMass's safety stop would end random episodes early; without it every episode but a faulty one is full."""
TIME_LIMIT = {row.id: row.max_episode_steps for row in ENVIRONMENTS}
WRAPPER_MODULE = "impedance_gym_test_fault_injection"
"""A module name under which :class:`FaultInjector` is importable for train's ``env_wrapper`` entry."""


@pytest.fixture(scope="module", autouse=True)
def _one_torch_thread():
    """Small MLPs train fastest on one thread, and the CPU is shared (train() does the same)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


class FaultInjector(gym.Wrapper):
    """Corrupts the base env's state just before steps ``fault_steps`` (1-based, counted over the wrapper's life).

    Args:
        env: the env to corrupt (its ``unwrapped`` is a robosuite env or UnitMass).
        fault_steps: step numbers at which to corrupt the state first.
        kind: ``"nan_qvel"`` (robosuite: every joint velocity NaN), ``"nan_state"`` (UnitMass: qd NaN) or
            ``"runaway"`` (UnitMass: qd far beyond ``DIVERGED_VELOCITY``, finite).
        log: if given, every step is recorded in ``FaultInjector.LOGS[log]`` (plain data, so the
            wrapper can be configured from a training run's YAML).
    """

    LOGS: ClassVar[dict[str, list[dict[str, Any]]]] = {}

    def __init__(self, env: gym.Env, fault_steps: Iterable[int] = (), kind: str = "nan_qvel", log: str | None = None):
        super().__init__(env)
        if kind not in ("nan_qvel", "nan_state", "runaway"):
            raise ValueError(f"unknown fault kind {kind!r}")
        self.fault_steps = frozenset(int(step) for step in fault_steps)
        self.kind = kind
        self.calls = 0
        self.log = None if log is None else FaultInjector.LOGS.setdefault(log, [])

    def _corrupt(self) -> None:
        base = self.env.unwrapped
        if self.kind == "nan_qvel":
            base.data.qvel[:] = np.nan
        elif self.kind == "nan_state":
            base._qd = np.array([np.nan])
        else:
            base._qd = np.array([100.0 * DIVERGED_VELOCITY])

    def step(self, action):
        self.calls += 1
        injected = self.calls in self.fault_steps
        if injected:
            self._corrupt()
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self.log is not None:
            self.log.append(
                {
                    "step": self.calls,
                    "injected": injected,
                    "terminated": bool(terminated),
                    "truncated": bool(truncated),
                    "sim_unstable": bool(info["sim_unstable"]),
                    "obs_finite": bool(np.isfinite(obs).all()),
                    "reward": float(reward),
                }
            )
        return obs, reward, terminated, truncated, info


class StepRecorder(BaseCallback):
    """Records what SB3 saw at every step of env 0: flags, finiteness of the next observation, finished episodes."""

    def __init__(self) -> None:
        super().__init__()
        self.steps: list[dict[str, Any]] = []
        self.episodes: list[dict[str, Any]] = []

    def _on_step(self) -> bool:
        info, done, obs = self.locals["infos"][0], bool(self.locals["dones"][0]), self.locals["new_obs"][0]
        truncated = bool(info.get("TimeLimit.truncated", False))
        self.steps.append(
            {
                "sim_unstable": bool(info["sim_unstable"]),
                "terminated": done and not truncated,
                "truncated": truncated,
                "obs_finite": bool(np.isfinite(obs).all()),  # after a done: the next episode's first observation
            }
        )
        if "episode" in info:  # Monitor's summary, with sim_unstable of the episode's last step
            self.episodes.append({**info["episode"], "sim_unstable": bool(info["sim_unstable"])})
        return True


def assert_parameters_finite(model) -> None:
    for name, parameter in model.policy.named_parameters():
        assert torch.isfinite(parameter).all(), f"{name} went non-finite: a fault leaked into training"


def check_fault_log(steps: list[dict[str, Any]], fault_steps: Iterable[int], time_limit: int) -> None:
    """``steps[i]`` is env step i + 1: faults end their episode as unstable, everything else is a normal episode."""
    fault_steps = sorted(fault_steps)
    assert len(steps) >= max(fault_steps), "training stopped before the last injected fault"
    unstable = [i + 1 for i, step in enumerate(steps) if step["sim_unstable"]]
    assert unstable == fault_steps, f"unstable at steps {unstable}, faults injected at {fault_steps}"
    for number in fault_steps:
        step = steps[number - 1]
        assert step["terminated"] and not step["truncated"], f"the fault at step {number} did not terminate"
    assert all(step["obs_finite"] for step in steps), "a non-finite observation reached the learner"
    # A full, normal episode after the last fault: it ran to the time limit without diverging.
    after = steps[fault_steps[-1] :]
    assert len(after) >= time_limit, "too few steps after the last fault to see a full episode"
    ends = [i for i, step in enumerate(after) if step["terminated"] or step["truncated"]]
    assert ends, "no episode ended after the last fault"
    assert after[ends[0]]["truncated"] and ends[0] + 1 == time_limit, "the episode after the fault was not normal"


def make_faulty_env(env_id: str, fault_steps: Iterable[int], kind: str) -> DummyVecEnv:
    def factory() -> gym.Env:
        env = FaultInjector(gym.make(env_id, **ENV_KWARGS.get(env_id, {})), fault_steps, kind)
        return Monitor(env, info_keywords=("sim_unstable",))

    return DummyVecEnv([factory])


def run_sb3(algo, env_id: str, kind: str, fault_steps: tuple[int, ...], total: int, **kwargs) -> tuple[Any, Any]:
    venv = make_faulty_env(env_id, fault_steps, kind)
    try:
        model = algo("MlpPolicy", venv, seed=0, device="cpu", **kwargs)
        recorder = StepRecorder()
        model.learn(total_timesteps=total, callback=recorder)
        assert model.num_timesteps >= total
        return model, recorder
    finally:
        venv.close()


def check_episodes(recorder: StepRecorder, n_faults: int, time_limit: int) -> None:
    flagged = [episode for episode in recorder.episodes if episode["sim_unstable"]]
    assert len(flagged) == n_faults, "every fault ends exactly one episode, with its flag"
    assert all(np.isfinite(episode["r"]) for episode in recorder.episodes)
    assert any(not episode["sim_unstable"] and episode["l"] == time_limit for episode in recorder.episodes)


# -- SB3 directly --------------------------------------------------------------------------------
def test_ppo_on_unit_mass_survives_runaway_faults():
    faults = (40, 130)
    model, recorder = run_sb3(
        PPO, UNIT_MASS, "runaway", faults, total=320, n_steps=64, batch_size=64, n_epochs=2,
        policy_kwargs={"net_arch": [32, 32]},
    )  # fmt: skip
    check_fault_log(recorder.steps, faults, TIME_LIMIT[UNIT_MASS])
    check_episodes(recorder, len(faults), TIME_LIMIT[UNIT_MASS])
    assert_parameters_finite(model)


@pytest.mark.slow  # learning (SAC, 240 steps): 2.3-4.6 s on 2 shared cores; PPO covers runaway faults fast
def test_sac_on_unit_mass_survives_runaway_faults():
    faults = (30, 100)
    model, recorder = run_sb3(
        SAC, UNIT_MASS, "runaway", faults, total=240, learning_starts=50, batch_size=32,
        policy_kwargs={"net_arch": [32, 32]},
    )  # fmt: skip
    check_fault_log(recorder.steps, faults, TIME_LIMIT[UNIT_MASS])
    check_episodes(recorder, len(faults), TIME_LIMIT[UNIT_MASS])
    assert_parameters_finite(model)


@pytest.mark.slow  # learning on a robosuite scene: 4.0-4.6 s on 2 shared cores
def test_ppo_on_a_robosuite_env_survives_nan_velocities():
    limit = TIME_LIMIT[ROBOSUITE_ENV]
    faults = (20, limit + 40)  # a fault, a full episode, another fault
    model, recorder = run_sb3(
        PPO, ROBOSUITE_ENV, "nan_qvel", faults, total=192, n_steps=32, batch_size=32, n_epochs=1,
        policy_kwargs={"net_arch": [32, 32]},
    )  # fmt: skip
    steps = recorder.steps
    unstable = [i + 1 for i, step in enumerate(steps) if step["sim_unstable"]]
    assert unstable == list(faults)
    for number in faults:
        assert steps[number - 1]["terminated"] and not steps[number - 1]["truncated"]
    assert all(step["obs_finite"] for step in steps)
    between = steps[faults[0] : faults[1] - 1]  # the episode after the first fault ran to its time limit
    assert between[limit - 1]["truncated"] and not any(step["terminated"] for step in between)
    check_episodes(recorder, len(faults), limit)
    assert_parameters_finite(model)


@pytest.mark.slow  # a learning run: the slow tier (make test-all)
def test_sac_on_unit_mass_survives_a_nan_state():
    faults = (30,)
    model, recorder = run_sb3(
        SAC, UNIT_MASS, "nan_state", faults, total=160, learning_starts=40, batch_size=64,
        policy_kwargs={"net_arch": [32, 32]},
    )  # fmt: skip
    check_episodes(recorder, len(faults), TIME_LIMIT[UNIT_MASS])
    assert_parameters_finite(model)


# -- impedance_gym.train's run function ----------------------------------------------------------
@pytest.fixture
def wrapper_module():
    """Make :class:`FaultInjector` importable by name, as train's ``env_wrapper`` entry needs."""
    module = types.ModuleType(WRAPPER_MODULE)
    module.FaultInjector = FaultInjector
    sys.modules[WRAPPER_MODULE] = module
    yield f"{WRAPPER_MODULE}.FaultInjector"
    del sys.modules[WRAPPER_MODULE]
    FaultInjector.LOGS.clear()


@pytest.mark.parametrize(
    ("algo", "hyperparams"),
    [
        ("ppo", {"n_steps": 64, "batch_size": 64, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[32, 32])"}),
        pytest.param(  # SAC: 3.1-6.3 s on 2 shared cores
            "sac",
            {"learning_starts": 50, "batch_size": 32, "policy_kwargs": "dict(net_arch=[32, 32])"},
            marks=pytest.mark.slow,
        ),
    ],
)
def test_train_run_survives_injected_faults(tmp_path, wrapper_module, algo, hyperparams):
    faults = [30, 100]
    wrapper = {wrapper_module: {"fault_steps": faults, "kind": "runaway", "log": algo}}
    config = resolve_config(
        UNIT_MASS, algo, seed=3, steps=256, n_envs=1, env_kwargs=ENV_KWARGS[UNIT_MASS],
        hyperparams={**hyperparams, "env_wrapper": wrapper},
        run={"eval_freq": 0, "checkpoint_freq": 0, "vec_env": "dummy"},
    )  # fmt: skip
    result = train(config, tmp_path / algo, command="pytest", verbose=0)
    assert result.timesteps >= 256
    assert read_snapshot(result.out / "final") is not None, "the run did not save its final model"
    check_fault_log(FaultInjector.LOGS[algo], faults, TIME_LIMIT[UNIT_MASS])
    # The Monitor's record (written beside the run) has the faulty episodes, cut short, and finite returns.
    lines = (result.out / "monitor" / "env0.monitor.csv").read_text(encoding="utf-8").splitlines()
    rows = [line.split(",") for line in lines[2:]]  # a JSON header line, then the column names
    lengths = [int(row[1]) for row in rows]
    assert 30 in lengths and all(np.isfinite(float(row[0])) for row in rows)
    final = result.out / "final"
    model = {"ppo": PPO, "sac": SAC}[algo].load(final / read_snapshot(final)["files"]["model"])
    assert_parameters_finite(model)
