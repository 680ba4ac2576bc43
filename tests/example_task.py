"""A task added as a user would: this one file (an env class, its hand schedule and its card).

``tests/test_task_card.py`` registers :data:`CARD` inside the test only, and checks every consumer sees it.
The env is UnitMass-v0 against a softer wall with a wider force band; its hyperparameter folder is given
by the test (an absolute path, as for a task that lives outside the package).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from impedance_gym.envs import CampaignCard, OracleCard, TaskCard
from impedance_gym.envs.task_card import GROUP_NAMES_UNIT_MASS
from impedance_gym.envs.unit_mass_v0 import UnitMassEnv
from impedance_gym.policies.schedules import PhaseGains, ScheduleParams

ENV_ID = "impedance_gym_test/SoftWall-v0"
EPISODE_STEPS = 37


class SoftWallEnv(UnitMassEnv):
    """UnitMass-v0 against a 2 kN/m wall with a 6-14 N band (all else UnitMass-v0's)."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault("wall_stiffness", 2e3)
        kwargs.setdefault("force_band", (6.0, 14.0))
        super().__init__(**kwargs)


def soft_wall_hand(env: gym.Env) -> ScheduleParams:
    """A constant, soft schedule (K* 150 N/m, zeta 1) in both phases."""
    gains = PhaseGains(K={"axis": 150.0}, damping_ratio={"axis": 1.0})
    return ScheduleParams(free=gains, contact=gains, contact_threshold=1.0)


def card(hyperparams: str) -> TaskCard:
    """The task's card, its YAMLs in the folder ``hyperparams``."""
    return TaskCard(
        id=ENV_ID,
        entry_point=f"{__name__}:SoftWallEnv",
        max_episode_steps=EPISODE_STEPS,
        backend="numpy",
        scripted_policy="impedance_gym.policies.scripted:UnitMassApproachPress",
        hand_schedule=f"{__name__}:soft_wall_hand",
        oracle=OracleCard("success", ("success", "peak_force"), (2.0, 20.0), 1.0, GROUP_NAMES_UNIT_MASS),
        hyperparams=hyperparams,
        campaigns=(
            CampaignCard(
                name="softwall_test", agents=(), runs="runs/t", oracle="runs/o", eval_out="runs/e", budget="none"
            ),
        ),
    )
