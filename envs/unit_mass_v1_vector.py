"""``impedance_gym/UnitMass-v1`` as a numpy-batched Gymnasium ``VectorEnv``: UnitMass-v0's, with v1's vibrations.

``gym.make_vec("impedance_gym/UnitMass-v1", num_envs=N, vectorization_mode="vector_entry_point", **kwargs)``
returns :class:`UnitMassV1VectorEnv`: :class:`~impedance_gym.envs.unit_mass_v0_vector.UnitMassVectorEnv`'s
batching, autoreset and bad-input rules, with each body a
:class:`~impedance_gym.envs.unit_mass_v1.UnitMassV1Env` bit for bit (the same draws in the same order, the
same :func:`~impedance_gym.envs.unit_mass_v1.wall_motion` and
:func:`~impedance_gym.envs.unit_mass_v1.disturbance_force`; ``tests/test_unit_mass_v1.py`` checks it).
Its info adds v1's ``touched``, ``tracking_error_max``, ``disturbance_amplitude`` and
``vibration_amplitude``, and ``task_failed`` (a bool per body: the single env's ``failure`` is not None).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from .unit_mass_v0_vector import UnitMassVectorEnv
from .unit_mass_v1 import UnitMassV1Env, disturbance_force, wall_motion


class UnitMassV1VectorEnv(UnitMassVectorEnv):
    """N UnitMass-v1 bodies in numpy arrays (see the module docstring)."""

    env_class: ClassVar[type[UnitMassV1Env]] = UnitMassV1Env

    def _initial_row(self) -> dict[str, np.ndarray]:
        row = super()._initial_row()
        for key in ("disturbance_amplitude", "disturbance_phase", "vibration_amplitude", "vibration_phase"):
            row[key] = np.zeros(1)
        row["tracking_error_max"] = np.zeros(1)
        row["touched"] = np.zeros(1, dtype=bool)
        row["task_failed"] = np.zeros(1, dtype=bool)
        return row

    def _draw_variant(self, rng: np.random.Generator) -> tuple[float, ...]:
        env = self.template
        return (
            rng.uniform(*env.disturbance_range),
            rng.uniform(0.0, 2.0 * np.pi),
            rng.uniform(*env.vibration_range),
            rng.uniform(0.0, 2.0 * np.pi),
        )

    def _reset_variant(self, index: np.ndarray, draws: np.ndarray) -> None:
        s = self._state
        for column, key in enumerate(
            ("disturbance_amplitude", "disturbance_phase", "vibration_amplitude", "vibration_phase")
        ):
            s[key][index] = draws[:, column]

    def _wall(self, time: np.ndarray, surface: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = self._state
        return wall_motion(surface, s["vibration_amplitude"], s["vibration_phase"], self.template.vibration_freq, time)

    def _push(self, time: np.ndarray, force: np.ndarray, tracking_error: np.ndarray, live: np.ndarray) -> np.ndarray:
        s, env = self._state, self.template
        touched = s["touched"] | (live & (force > 0.0))
        free = live & ~touched
        s["tracking_error_max"] = np.where(
            free, np.maximum(s["tracking_error_max"], np.abs(tracking_error)), s["tracking_error_max"]
        )
        s["touched"] = touched
        push = disturbance_force(
            s["disturbance_amplitude"], s["disturbance_phase"], env.disturbance_freq, env.disturbance_ramp, time
        )
        return np.where(touched, 0.0, push)

    def _variant_failure(self, over_limit: np.ndarray, unstable: np.ndarray) -> np.ndarray:
        s, env = self._state, self.template
        tracking = s["tracking_error_max"] > env.tracking_tolerance
        limit = over_limit & env.terminate_on_force_limit
        s["task_failed"] = s["task_failed"] | ((tracking | limit) & ~unstable)
        return s["task_failed"] & ~unstable

    def _variant_infos(self) -> dict[str, np.ndarray]:
        s = self._state
        keys = ("touched", "tracking_error_max", "disturbance_amplitude", "vibration_amplitude", "task_failed")
        return {key: s[key].copy() for key in keys} | {"is_success": s["held"] & ~s["failed"] & ~s["task_failed"]}
