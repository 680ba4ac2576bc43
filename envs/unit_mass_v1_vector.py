"""``impedance_gym/UnitMass-v1`` as a numpy-batched Gymnasium ``VectorEnv``: UnitMass-v0's, with v1's vibrations.

``gym.make_vec("impedance_gym/UnitMass-v1", num_envs=N, vectorization_mode="vector_entry_point", **kwargs)``
returns :class:`UnitMassV1VectorEnv`: :class:`~impedance_gym.envs.unit_mass_v0_vector.UnitMassVectorEnv`'s
batching, autoreset and bad-input rules, with each body a
:class:`~impedance_gym.envs.unit_mass_v1.UnitMassV1Env` bit for bit (the same draws in the same order, the
same :func:`~impedance_gym.envs.unit_mass_v1.wall_motion` and
:func:`~impedance_gym.envs.unit_mass_v1.disturbance_force`; ``tests/test_unit_mass_v1.py`` checks it).
Its info adds v1's ``touched``, ``tracking_error_max``, ``tracking_violated``, ``disturbance_amplitude`` and
``vibration_amplitude``, and ``task_failed`` (a bool per body: the single env's ``failure`` is not None).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from .unit_mass_v0_vector import UnitMassVectorEnv
from .unit_mass_v1 import EPISODE_DRAWS, UnitMassV1Env, disturbance_force, draw_episode, wall_motion


class UnitMassV1VectorEnv(UnitMassVectorEnv):
    """N UnitMass-v1 bodies in numpy arrays (see the module docstring)."""

    env_class: ClassVar[type[UnitMassV1Env]] = UnitMassV1Env

    def _initial_row(self) -> dict[str, np.ndarray]:
        row = super()._initial_row()
        for key in EPISODE_DRAWS:
            row[key] = np.zeros(1)
        row["tracking_error_max"] = np.zeros(1)
        row["tracking_error_step"] = np.zeros(1)
        row["touched"] = np.zeros(1, dtype=bool)
        row["tracking_violated"] = np.zeros(1, dtype=bool)
        row["task_failed"] = np.zeros(1, dtype=bool)
        return row

    def _draw_variant(self, rng: np.random.Generator) -> tuple[float, ...]:
        return draw_episode(rng, self.template)

    def _reset_variant(self, index: np.ndarray, draws: np.ndarray) -> None:
        s = self._state
        for column, key in enumerate(EPISODE_DRAWS):
            s[key][index] = draws[:, column]

    def _wall(self, time: np.ndarray, surface: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = self._state
        return wall_motion(surface, s["vibration_amplitude"], s["vibration_phase"], self.template.vibration_freq, time)

    def _push(self, time: np.ndarray, force: np.ndarray, tracking_error: np.ndarray, live: np.ndarray) -> np.ndarray:
        s, env = self._state, self.template
        touched = s["touched"] | (live & (force > 0.0))
        free = live & ~touched
        s["tracking_error_step"] = np.where(
            free, np.maximum(s["tracking_error_step"], np.abs(tracking_error)), s["tracking_error_step"]
        )
        s["touched"] = touched
        push = disturbance_force(
            s["disturbance_amplitude"], s["disturbance_phase"], env.disturbance_freq, env.disturbance_ramp, time
        )
        return np.where(touched, 0.0, push)

    def _variant_terms(
        self,
        terms: dict[str, np.ndarray],
        reward: np.ndarray,
        over_limit: np.ndarray,
        unstable: np.ndarray,
        remaining: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        s, env = self._state, self.template
        violated = (s["tracking_error_step"] > env.tracking_tolerance) & ~unstable
        s["tracking_error_max"] = np.maximum(s["tracking_error_max"], s["tracking_error_step"])
        s["tracking_error_step"] = np.zeros(self.num_envs)
        s["tracking_violated"] = s["tracking_violated"] | violated
        terms["tracking"] = np.where(violated, -env.reward_weights["tracking"], 0.0)
        reward = reward + terms["tracking"]
        s["task_failed"] = s["task_failed"] | (over_limit & env.terminate_on_force_limit & ~unstable)
        failed = s["task_failed"] & ~unstable
        # the worst stable rate for the step and each one it cuts off, as the single env's failed term
        terms["failed"] = np.where(failed, env.worst_step_reward() * remaining - reward, 0.0)
        return reward + terms["failed"], failed

    def _variant_infos(self) -> dict[str, np.ndarray]:
        s = self._state
        keys = ("touched", "tracking_error_max", "tracking_violated", "disturbance_amplitude", "vibration_amplitude")
        success = s["held"] & ~s["failed"] & ~s["task_failed"] & ~s["tracking_violated"]
        return {key: s[key].copy() for key in keys} | {"task_failed": s["task_failed"].copy(), "is_success": success}
