"""The Reach scene: a robot beside an empty table (robosuite registers it by its class name on import).

The task that uses it, with its spec, is :mod:`impedance_gym.envs.reach_v0`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.arenas import TableArena
from robosuite.models.tasks import ManipulationTask


class ImpedanceReachScene(ManipulationEnv):
    """robosuite scene for Reach: a robot beside an empty table (registered with robosuite by subclassing)."""

    def __init__(self, robots, reward_shaping: bool = True, **kwargs: Any) -> None:
        self.table_full_size = (0.8, 0.8, 0.05)
        self.table_offset = np.array((0.0, 0.0, 0.8))
        super().__init__(robots=robots, **kwargs)

    def _load_model(self) -> None:
        super()._load_model()
        offset = self.robots[0].robot_model.base_xpos_offset["table"](self.table_full_size[0])
        self.robots[0].robot_model.set_base_xpos(offset)
        arena = TableArena(table_full_size=self.table_full_size, table_offset=self.table_offset)
        arena.set_origin([0, 0, 0])
        self.model = ManipulationTask(mujoco_arena=arena, mujoco_robots=[r.robot_model for r in self.robots])

    def reward(self, action=None) -> float:
        return 0.0

    def _check_success(self) -> bool:
        return False
