"""A Gymnasium ``VectorEnv`` (autoreset ``SAME_STEP``) as a stable-baselines3 ``VecEnv``.

stable-baselines3 resets an env in the step that ends its episode, returns the first observation of the
next one and puts the last one in ``infos[i]["terminal_observation"]``, with ``"TimeLimit.truncated"``
for a truncation. Gymnasium's ``SAME_STEP`` mode does the same reset and puts the last observation and
info in ``info["final_obs"]`` / ``info["final_info"]``; this adapter translates one into the other.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn


def _per_env(info: dict[str, Any], i: int) -> dict[str, Any]:
    """Env ``i``'s entries of a Gymnasium vector info (the ``_key`` masks say which envs have each key)."""
    return {
        key: value[i]
        for key, value in info.items()
        if not key.startswith("_")
        and key not in ("final_obs", "final_info")
        and info.get(f"_{key}", None) is not None
        and bool(info[f"_{key}"][i])
    }


class VectorEnvAdapter(VecEnv):
    """``venv`` (a Gymnasium VectorEnv in ``AutoresetMode.SAME_STEP``) with stable-baselines3's VecEnv API.

    Raises:
        ValueError: ``venv`` does not autoreset in the same step.
    """

    def __init__(self, venv: VectorEnv) -> None:
        mode = venv.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(f"the vector env must autoreset in the same step (AutoresetMode.SAME_STEP), got {mode}")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        seeds = self._seeds if any(seed is not None for seed in self._seeds) else None
        obs, info = self.venv.reset(seed=seeds)
        self._reset_seeds()
        self.reset_infos = [_per_env(info, i) for i in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        final = info.get("final_info", {})
        infos = []
        for i in range(self.num_envs):
            if dones[i]:
                entry = _per_env(final, i)
                entry["terminal_observation"] = info["final_obs"][i]
                entry["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            else:
                entry = _per_env(info, i)
            infos.append(entry)
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.venv, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: VecEnvIndices = None, **kwargs: Any) -> list[Any]:
        result = getattr(self.venv, method_name)(*args, **kwargs)
        return [result] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def _get_indices(self, indices: VecEnvIndices) -> Sequence[int] | Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices
