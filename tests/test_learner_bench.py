"""train.learner_bench (``impedance-gym bench --learner``): rates that are measured, a missing library reported as
such, and its typed errors (issue 24). The figures themselves are benchmarks (docs/training.md), not tested."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import impedance_gym  # noqa: F401  (registers the ids)
from impedance_gym.train.learner_bench import (
    LearnerBenchError,
    LearnerCandidate,
    LearnerRow,
    arm_tasks,
    env_rate,
    format_learner_table,
    learner_bench,
    update_rate,
)

SPACES = gym.spaces.Box(-1.0, 1.0, (5,), np.float32), gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
TINY = LearnerCandidate("tiny SAC", "stable_baselines3", "SAC", (8,), gradient_steps=2, batch_size=16)


def test_an_update_rate_is_measured_and_a_missing_library_is_none() -> None:
    rate = update_rate(TINY, *SPACES, calls=2)
    assert rate is not None and math.isfinite(rate) and rate > 0.0
    missing = LearnerCandidate("nothing", "no_such_learner_library", "SAC", (8,), 2)
    assert update_rate(missing, *SPACES) is None


def test_the_sbx_default_with_a_layer_norm_critic_is_measured() -> None:
    from impedance_gym.train.learner_bench import CANDIDATES

    default = [c for c in CANDIDATES if "sbx_sac.yml default" in c.name]
    assert [(c.module, c.algo, c.net_arch, c.gradient_steps, c.layer_norm) for c in default] == [
        ("sbx", "SAC", (64, 64), 32, True)
    ]
    tiny = LearnerCandidate("tiny sbx SAC", "sbx", "SAC", (8,), gradient_steps=2, batch_size=16, layer_norm=True)
    rate = update_rate(tiny, *SPACES, calls=2)
    assert rate is not None and math.isfinite(rate) and rate > 0.0


def test_the_table_reports_the_ratio_and_a_missing_library() -> None:
    rows = [LearnerRow("a/B-v0", "fast", 200.0, 300.0), LearnerRow("a/B-v0", "slow", 200.0, 100.0),
            LearnerRow("a/B-v0", "absent", 200.0, None)]  # fmt: skip
    table = format_learner_table(rows).splitlines()
    assert table[2] == "| a/B-v0 | fast | 200 | 300 | 1.50 | yes |"
    assert table[3] == "| a/B-v0 | slow | 200 | 100 | 0.50 | no |"
    assert table[4] == "| a/B-v0 | absent | 200 | not installed | — | — |"


def test_one_bench_row_per_task_and_candidate() -> None:
    rows = learner_bench(["impedance_gym/UnitMass-v1"], [TINY], env_steps=20, calls=1)
    assert len(rows) == 1 and rows[0].env_steps_per_second > 0.0 and rows[0].keeps_up_at_utd > 0.0
    assert env_rate("impedance_gym/UnitMass-v1", steps=20) > 0.0
    assert set(arm_tasks()) == {"impedance_gym/Door-v0", "impedance_gym/Wipe-v0", "impedance_gym/Wipe-v1",
                                "impedance_gym/PegInHole-v0", "impedance_gym/PegInHole-v1",
                                "impedance_gym/FeederInsert-v0", "impedance_gym/Polish-v0"}  # fmt: skip


@pytest.mark.parametrize(("ids", "candidates", "message"), [([], [TINY], "at least one env id"),
                                                            (["x/Y-v0"], [], "at least one learner")])  # fmt: skip
def test_empty_input_is_a_typed_error(ids: list[str], candidates: list, message: str) -> None:
    with pytest.raises(LearnerBenchError, match=message):
        learner_bench(ids, candidates)
