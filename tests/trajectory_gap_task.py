"""A hand-made trajectory gap (issue 27): UnitMass-v0 whose scripted press plans its goal for 300 N/m at any K*.

The press puts its goal ``10 N / 300 N/m`` past the surface *estimate* (error sigma = 1 cm) whatever stiffness it
holds, as UnitMass-v0's press did before issue 12's review. At a fixed K* the steady force is then
``K* (3.3 cm + e)``: inside the 8-12 N band only for K* near 300 N/m and ``|e| < 6.7 mm`` (about half the
episodes), so the best fixed gains lose to a schedule whose force loop sets K* from the force reading. The loss
is the trajectory's: a guarded approach with admittance on the force reading
(:class:`~impedance_gym.policies.force_aware.UnitMassGuardedAdmittance`) at a fixed K* holds 10 N wherever the
surface is. ``tests/test_oracle_trajectory.py`` registers :func:`card` inside its tests only.
"""

from __future__ import annotations

import numpy as np

from impedance_gym.envs import OracleCard, TaskCard
from impedance_gym.envs.task_card import GROUP_NAMES_UNIT_MASS
from impedance_gym.envs.unit_mass_v0 import UnitMassEnv
from impedance_gym.policies.scripted import ScriptedPolicy

ENV_ID = "impedance_gym_test/PlannedPress-v0"


class PlannedPressEnv(UnitMassEnv):
    """UnitMass-v0 unchanged (a class of its own, so that its card is found by class)."""


class PlannedFor300Press(ScriptedPolicy):
    """Full speed to the goal ``estimate + 10 N / 300 N/m``, slowly (0.2 m/s) from 2 sigma before the estimate."""

    def action(self, obs: np.ndarray) -> np.ndarray:
        env, state = self.unwrapped, self.unwrapped.state
        estimate, goal = state["surface_estimate"], state["goal"]
        target = estimate + float(np.mean(env.force_band)) / 300.0
        step = env.max_increment if goal < estimate - 2.0 * env.surface_noise else 0.2 / env.control_freq
        return self.layout.encode(trajectory=np.array([float(np.clip(target - goal, -step, step)) / env.max_increment]))


def card() -> TaskCard:
    return TaskCard(
        id=ENV_ID,
        entry_point=f"{__name__}:PlannedPressEnv",
        max_episode_steps=60,
        backend="numpy",
        scripted_policy=f"{__name__}:PlannedFor300Press",
        hand_schedule="impedance_gym.policies.schedules:unit_mass_hand",
        oracle=OracleCard("success", ("success", "peak_force"), (2.0, 25.0), 1.0, GROUP_NAMES_UNIT_MASS),
        force_aware_trajectory="impedance_gym.policies.force_aware:UnitMassGuardedAdmittance",
    )
