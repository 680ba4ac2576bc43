"""The shipped tasks' cards (:class:`~impedance_gym.envs.task_card.TaskCard`), one per registered id.

Each card is its task's one home: registration, scripted baseline, hand schedule, oracle objective,
hyperparameter folder, benchmark roles and campaigns. The env classes' docstrings are their specs. A new
task adds its env file and its card here (or calls :func:`~impedance_gym.envs.task_card.register_task`
with a card of its own, from anywhere).
"""

from __future__ import annotations

from .task_card import GROUP_NAMES_UNIT_MASS, CampaignCard, OracleCard, TaskCard

_SCRIPTED = "impedance_gym.policies.scripted"
_SCHEDULES = "impedance_gym.policies.schedules"
_FORCE_AWARE = "impedance_gym.policies.force_aware"
_MODES = ("variable_kd", "variable_full", "fixed")


def _agents(prefix: str, seeds: tuple[int, ...], suffix: str = "") -> tuple[str, ...]:
    """Shipped agent names ``{prefix}_{mode}_seed{seed}{suffix}``, mode-major over :data:`_MODES`."""
    return tuple(f"{prefix}_{mode}_seed{seed}{suffix}" for mode in _MODES for seed in seeds)


SHIPPED_TASKS: tuple[TaskCard, ...] = (
    TaskCard(
        id="impedance_gym/UnitMass-v0",
        entry_point="impedance_gym.envs.unit_mass_v0:UnitMassEnv",
        max_episode_steps=60,
        backend="numpy",
        vector_entry_point="impedance_gym.envs.unit_mass_v0_vector:UnitMassVectorEnv",
        scripted_policy=f"{_SCRIPTED}:UnitMassApproachPress",
        force_aware_trajectory=f"{_FORCE_AWARE}:UnitMassGuardedAdmittance",
        hand_schedule=f"{_SCHEDULES}:unit_mass_hand",
        oracle=OracleCard(
            "success", ("success", "time_to_success", "peak_force"), (2.0, 25.0), 1.0, GROUP_NAMES_UNIT_MASS
        ),
        campaigns=(
            CampaignCard(
                name="unitmass_v0",
                agents=_agents("unitmass_ppo", (0, 1, 2)),
                runs="runs/campaign/unitmass",
                oracle="runs/oracle/unitmass",
                eval_out="runs/campaign/unitmass_full_eval",
                budget="PPO from scratch, 1M env steps x 3 seeds per gains mode",
                fixed_levels=("low", "medium", "high"),
            ),
        ),
    ),
    TaskCard(
        id="impedance_gym/UnitMass-v1",
        entry_point="impedance_gym.envs.unit_mass_v1:UnitMassV1Env",
        max_episode_steps=80,
        backend="numpy",
        vector_entry_point="impedance_gym.envs.unit_mass_v1_vector:UnitMassV1VectorEnv",
        scripted_policy=f"{_SCRIPTED}:UnitMassGuardedPress",
        force_aware_trajectory=f"{_FORCE_AWARE}:UnitMassGuardedAdmittance",
        hand_schedule=f"{_SCHEDULES}:unit_mass_v1_hand",
        oracle=OracleCard(
            "success", ("success", "time_to_success", "peak_force"), (2.0, 25.0), 0.5, GROUP_NAMES_UNIT_MASS
        ),
        campaigns=(
            CampaignCard(
                name="unitmass_v1_2M",
                agents=_agents("unitmass_v1_ppo", (0, 1, 2), "_2M"),
                runs="runs/campaign/unitmass_v1_2M",
                oracle="runs/oracle/unitmass_v1",
                eval_out="runs/campaign/unitmass_v1_2M_full_eval",
                budget="PPO from scratch, 2M env steps x 3 seeds per gains mode",
                fixed_levels=("low", "medium", "high"),
            ),
            CampaignCard(
                name="unitmass_v1_sbx",
                agents=tuple(
                    f"unitmass_v1_sbx_sac_{mode}_seed{seed}_200k"
                    for mode in ("variable_kd", "fixed")
                    for seed in (0, 1, 2)
                ),
                runs="runs/campaign/unitmass_v1_sbx",
                oracle="runs/oracle/unitmass_v1",
                eval_out="runs/campaign/unitmass_v1_sbx_eval",
                budget="sbx SAC (sbx_sac.yml: 20 demonstrations at the fixed gains, 50/50 batches, residual on the "
                "scripted press), 200k env steps x 3 seeds per gains mode",
                target="≥ 0.50 for each seed, stretch ≥ 0.80 (issue 24)",
            ),
        ),
    ),
    TaskCard(
        id="impedance_gym/Reach-v0",
        entry_point="impedance_gym.envs.reach_v0:ReachEnv",
        max_episode_steps=100,
        backend="robosuite",
        scripted_policy=f"{_SCRIPTED}:ReachPathFollower",
        physics_check=True,
    ),
    TaskCard(
        id="impedance_gym/Door-v0",
        entry_point="impedance_gym.envs.door_v0:DoorEnv",
        max_episode_steps=150,
        backend="robosuite",
        scripted_policy=f"{_SCRIPTED}:DoorHookAndPull",
        hand_schedule=f"{_SCHEDULES}:door_hand",
        oracle=OracleCard("success", ("success", "time_to_success", "peak_force"), (3.0, 60.0), 5.0),
        stock_robosuite_env="Door",
        bench_train=True,
        physics_check=True,
    ),
    TaskCard(
        id="impedance_gym/Wipe-v0",
        entry_point="impedance_gym.envs.wipe_v0:WipeEnv",
        max_episode_steps=200,
        backend="robosuite",
        scripted_policy=f"{_SCRIPTED}:WipeSweep",
        force_aware_trajectory=f"{_FORCE_AWARE}:WipeGuardedAdmittance",
        hand_schedule=f"{_SCHEDULES}:wipe_hand",
        oracle=OracleCard("success", ("success", "force_rmse", "peak_force"), (3.0, 40.0), 3.0),
        stock_robosuite_env="Wipe",
        bench_train=True,
        physics_check=True,
    ),
    TaskCard(
        id="impedance_gym/Wipe-v1",
        entry_point="impedance_gym.envs.wipe_v1:WipeV1Env",
        max_episode_steps=200,
        backend="robosuite",
        scripted_policy=f"{_SCRIPTED}:WipeNominalSweep",
        force_aware_trajectory=f"{_FORCE_AWARE}:WipeGuardedAdmittance",
        hand_schedule=f"{_SCHEDULES}:wipe_v1_hand",
        oracle=OracleCard(
            "success",
            ("success", "force_rmse", "peak_force"),
            (5.0, 15.0),
            1.0,
            force_loop=(("force_group", "vertical"), ("hold_without_contact", True)),
        ),
        campaigns=(
            CampaignCard(
                name="wipe_v1_res005",
                agents=_agents("wipe_v1_ppo", (0,), "_res005_100k"),
                runs="runs/campaign/wipe_v1_traj005",
                oracle="runs/oracle/wipe_v1",
                eval_out="runs/campaign/wipe_v1_res005_full_eval",
                budget="residual PPO, a reduced 100k env steps x 1 seed per gains mode",
            ),
        ),
    ),
    TaskCard(
        id="impedance_gym/PegInHole-v0",
        entry_point="impedance_gym.envs.peg_in_hole_v0:PegInHoleEnv",
        max_episode_steps=100,
        backend="robosuite",
        scripted_policy=f"{_SCRIPTED}:PegAlignAndDescend",
        force_aware_trajectory=f"{_FORCE_AWARE}:PegGuardedInsert",
        hand_schedule=f"{_SCHEDULES}:peg_hand",
        oracle=OracleCard("success", ("success", "peak_force", "time_to_success"), (3.0, 60.0), 3.0),
        bench_train=True,
        physics_check=True,
    ),
    TaskCard(
        id="impedance_gym/PegInHole-v1",
        entry_point="impedance_gym.envs.peg_in_hole_v1:PegInHoleV1Env",
        max_episode_steps=170,
        backend="robosuite",
        scripted_policy=f"{_SCRIPTED}:PegAlignAndDescendV1",
        force_aware_trajectory=f"{_FORCE_AWARE}:PegGuardedInsert",
        hand_schedule=f"{_SCHEDULES}:peg_v1_hand",
        oracle=OracleCard("success", ("success", "peak_force", "time_to_success"), (10.0, 80.0), 3.0),
        campaigns=(
            CampaignCard(
                name="peginhole_v1_res005",
                agents=_agents("peginhole_v1_ppo", (0, 1, 2), "_res005_100k"),
                runs="runs/campaign/peg_v1_res005",
                oracle="runs/oracle/peg_v1",
                eval_out="runs/campaign/peg_v1_res005_eval",
                budget="residual PPO, a reduced 100k env steps x 3 seeds per gains mode",
            ),
        ),
    ),
    TaskCard(
        id="impedance_gym/FeederInsert-v0",
        entry_point="impedance_gym.envs.feeder_insert_v0:FeederInsertEnv",
        max_episode_steps=80,
        backend="robosuite",
        scripted_policy=f"{_SCRIPTED}:FeederGuardedInsert",
        hand_schedule=f"{_SCHEDULES}:feeder_insert_hand",
        oracle=OracleCard("success", ("success", "peak_force", "time_to_success"), (5.0, 50.0), 14.0),
        force_aware_trajectory=f"{_SCRIPTED}:FeederGuardedInsert",
    ),
    TaskCard(
        id="impedance_gym/Polish-v0",
        entry_point="impedance_gym.envs.polish_v0:PolishV0Env",
        max_episode_steps=200,
        backend="robosuite",
        scripted_policy="impedance_gym.policies.polish:PolishForceAware",
        force_aware_trajectory="impedance_gym.policies.polish:PolishForceAware",
        hand_schedule="impedance_gym.policies.polish:polish_hand",
        oracle=OracleCard("success", ("success", "force_rmse", "peak_force"), (5.0, 15.0), 12.5),
    ),
)
"""Every task impedance_gym ships, in registration order."""
