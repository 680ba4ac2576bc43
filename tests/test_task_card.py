"""Task cards: one file plus its card adds a task that every consumer sees (issue 23), and the card's errors.

``example_task.py`` is the one file; its card is registered inside these tests only and removed after.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from example_task import ENV_ID, EPISODE_STEPS, SoftWallEnv, card

from impedance_gym.bench import contact_tasks, fuzz_configs, stock_tasks
from impedance_gym.envs import (
    ENVIRONMENTS,
    TaskCard,
    TaskCardError,
    UnknownTaskError,
    register_task,
    registered_episode_steps,
    task_card,
    task_cards,
    unregister_task,
)
from impedance_gym.envs.action_space import GAINS_MODES
from impedance_gym.envs.protocol import ImpedanceTaskEnv
from impedance_gym.eval.campaign.report import campaign_specs
from impedance_gym.eval.oracle import OracleSettings, oracle_task
from impedance_gym.eval.oracle import UnknownTaskError as OracleUnknownTask
from impedance_gym.eval.physics.check import arm_ids
from impedance_gym.policies import PhaseSchedule, ScheduledPolicy, hand_schedule, scripted_policy
from impedance_gym.policies.scripted import NoScriptedPolicyError, UnitMassApproachPress
from impedance_gym.train.config import default_algo, env_ids, resolve_config

SHIPPED_YAML = Path(__file__).resolve().parents[1] / "train" / "hyperparams" / "UnitMass-v0" / "ppo.yml"


@pytest.fixture
def example_task(tmp_path: Path):
    """The example task's card registered (YAMLs in a folder of the test's), removed afterwards."""
    folder = tmp_path / "hyperparams"
    folder.mkdir()
    shutil.copyfile(SHIPPED_YAML, folder / "ppo.yml")
    registered = register_task(card(str(folder)))
    yield registered
    unregister_task(ENV_ID)


def test_a_task_is_one_file_plus_its_card(example_task: TaskCard) -> None:
    env = gym.make(ENV_ID)
    assert env.spec.max_episode_steps == EPISODE_STEPS and env.unwrapped.episode_steps == EPISODE_STEPS
    assert env.unwrapped.wall_stiffness == 2e3 and isinstance(env.unwrapped, ImpedanceTaskEnv)
    env.reset(seed=0)
    assert isinstance(scripted_policy(env), UnitMassApproachPress)
    params = hand_schedule(env)
    assert params.free.K == {"axis": 150.0}
    _, _, _, _, info = env.step(ScheduledPolicy(env, PhaseSchedule(env, params)).predict(env.reset(seed=1)[0])[0])
    assert np.isclose(info["K"][0], 150.0)
    assert oracle_task(ENV_ID).headline == ("success", "peak_force")
    assert OracleSettings(ENV_ID).objectives == ("success",)
    assert ENV_ID in env_ids() and default_algo(ENV_ID) == "ppo"
    config = resolve_config(ENV_ID, steps=64, run={"vec_env": "dummy"})
    assert config.env_id == ENV_ID and config.hyperparams["n_envs"] == 16
    assert campaign_specs()["softwall_test"].env_id == ENV_ID
    assert ENV_ID not in arm_ids()  # a numpy task: no model sources to check
    assert fuzz_configs(ENV_ID) == [{"gains": mode} for mode in GAINS_MODES]  # bench's soak knows it as numpy
    assert ENV_ID not in stock_tasks() and ENV_ID not in contact_tasks()


def test_the_benchmarks_read_the_shipped_cards() -> None:
    assert stock_tasks() == {"impedance_gym/Door-v0": "Door", "impedance_gym/Wipe-v0": "Wipe"}
    assert set(contact_tasks()) == {"impedance_gym/PegInHole-v0", "impedance_gym/Wipe-v0", "impedance_gym/Door-v0"}


def test_unregistering_removes_the_task_everywhere(tmp_path: Path) -> None:
    register_task(card(str(tmp_path)))
    assert registered_episode_steps(SoftWallEnv) == EPISODE_STEPS
    unregister_task(ENV_ID)
    assert registered_episode_steps(SoftWallEnv) == 60  # its base's card, UnitMass-v0, again
    assert ENV_ID not in gym.registry and ENV_ID not in env_ids() and "softwall_test" not in campaign_specs()
    with pytest.raises(OracleUnknownTask, match="unknown contact task"):
        oracle_task(ENV_ID)
    with pytest.raises(UnknownTaskError, match=r"^no task card for 'impedance_gym_test/SoftWall-v0'; registered: \["):
        task_card(ENV_ID)


def test_the_shipped_cards_are_the_registration() -> None:
    assert [c.id for c in task_cards()][: len(ENVIRONMENTS)] == [row.id for row in ENVIRONMENTS]
    for row in ENVIRONMENTS:
        spec = gym.spec(row.id)
        assert (spec.entry_point, spec.max_episode_steps) == (row.entry_point, row.max_episode_steps)
    assert {c.id for c in task_cards() if c.scripted_policy is None} == set()


def test_a_second_card_for_an_id_is_refused_and_nothing_changes(example_task: TaskCard) -> None:
    assert register_task(example_task) is example_task  # the same card again: a no-op
    other = dataclasses.replace(example_task, max_episode_steps=5)
    with pytest.raises(TaskCardError, match="already registered with another card"):
        register_task(other)
    renamed = dataclasses.replace(example_task, id="impedance_gym_test/Other-v0")
    with pytest.raises(TaskCardError, match="campaign 'softwall_test' .* already"):
        register_task(renamed)
    assert task_card(ENV_ID) is example_task and "impedance_gym_test/Other-v0" not in gym.registry


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"id": "SoftWall"}, "id must read"),
        ({"entry_point": "no_colon"}, "entry_point must be a 'module:name'"),
        ({"hand_schedule": 3}, "hand_schedule must be a 'module:name'"),
        ({"max_episode_steps": 0}, "max_episode_steps must be a positive integer"),
        ({"max_episode_steps": True}, "max_episode_steps must be a positive integer"),
        ({"backend": "bullet"}, "backend must be one of"),
    ],
)
def test_a_malformed_card_is_a_typed_error(tmp_path: Path, change: dict, message: str) -> None:
    with pytest.raises(TaskCardError, match=message):
        dataclasses.replace(card(str(tmp_path)), **change)


def test_a_card_without_a_baseline_says_so(tmp_path: Path) -> None:
    register_task(dataclasses.replace(card(str(tmp_path)), scripted_policy=None, hand_schedule=None, campaigns=()))
    try:
        env = gym.make(ENV_ID)
        with pytest.raises(NoScriptedPolicyError, match="no scripted policy for 'impedance_gym_test/SoftWall-v0'"):
            scripted_policy(env)
    finally:
        unregister_task(ENV_ID)


def test_register_task_takes_only_cards() -> None:
    with pytest.raises(TaskCardError, match="takes a TaskCard, got dict"):
        register_task({"id": ENV_ID})  # type: ignore[arg-type]
