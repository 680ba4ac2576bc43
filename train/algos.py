"""From an rl-zoo3 hyperparameter entry to stable-baselines3 objects (the same reading rl-zoo3 makes).

Keys handled here rather than passed to the algorithm:

=========================  ====================================================================
key                        meaning
=========================  ====================================================================
``n_timesteps``            total steps (the run's ``steps``)
``n_envs``                 vectorised envs
``normalize``              ``true``, or a dict / a ``"dict(...)"`` string of VecNormalize kwargs
``env_kwargs``             keyword arguments of ``gym.make``
``env_wrapper``            ``"module.Class"``, ``{"module.Class": {kwargs}}``, or a list of them
``noise_type, noise_std``  ``"normal"`` or ``"ornstein-uhlenbeck"`` action noise (off-policy)
``policy``                 ``"MlpPolicy"`` or a dotted class path
``policy_kwargs``          a dict, or a ``"dict(...)"`` string (``nn`` is ``torch.nn``)
``learning_rate`` etc.     ``"lin_<x>"``: linear from x to 0; a number: constant
``train_freq``             a list becomes a tuple
=========================  ====================================================================
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from ..policies.artifacts import import_object
from .exceptions import InvalidHyperparamsError

SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
RUN_KEYS = frozenset({"n_timesteps", "n_envs", "normalize", "env_kwargs", "env_wrapper", "noise_type", "noise_std"})


def _evaluate_dict(key: str, value: Any) -> dict[str, Any]:
    if isinstance(value, str):
        import torch

        try:
            value = eval(value, {"__builtins__": {}}, {"dict": dict, "nn": torch.nn, "th": torch, "torch": torch})
        except Exception as error:
            raise InvalidHyperparamsError(f"{key}: cannot evaluate {value!r}: {error}") from error
    if not isinstance(value, dict):
        raise InvalidHyperparamsError(f"{key} must be a dict or a 'dict(...)' string, got {value!r}")
    return dict(value)


def normalize_kwargs(hyperparams: Mapping[str, Any]) -> dict[str, Any] | None:
    """VecNormalize keyword arguments, or None when the entry does not normalise.

    As in rl-zoo3, the algorithm's ``gamma`` (if set) is the reward normaliser's discount.
    """
    value = hyperparams.get("normalize", False)
    if value is False or value is None:
        return None
    kwargs = {} if value is True else _evaluate_dict("normalize", value)
    if "gamma" in hyperparams:
        kwargs["gamma"] = float(hyperparams["gamma"])
    return kwargs


def _schedule(key: str, value: Any) -> Any:
    from stable_baselines3.common.utils import ConstantSchedule, LinearSchedule

    if isinstance(value, str):
        kind, _, initial = value.partition("_")
        if kind != "lin":
            raise InvalidHyperparamsError(f"{key}: only 'lin_<value>' schedules are supported, got {value!r}")
        return LinearSchedule(float(initial), 0.0, 1.0)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return value if value < 0 else ConstantSchedule(float(value))  # negative disables (clip_range_vf)
    raise InvalidHyperparamsError(f"{key} must be a number or 'lin_<value>', got {value!r}")


def _action_noise(hyperparams: Mapping[str, Any], action_space: gym.spaces.Box) -> Any:
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    kind = hyperparams.get("noise_type")
    if kind is None:
        return None
    n = action_space.shape[0]
    sigma = float(hyperparams.get("noise_std", 0.1)) * np.ones(n)
    if kind.strip() == "normal":
        return NormalActionNoise(np.zeros(n), sigma)
    if kind.strip() == "ornstein-uhlenbeck":
        return OrnsteinUhlenbeckActionNoise(np.zeros(n), sigma)
    raise InvalidHyperparamsError(f"noise_type must be 'normal' or 'ornstein-uhlenbeck', got {kind!r}")


def algo_kwargs(hyperparams: Mapping[str, Any], action_space: gym.spaces.Box) -> dict[str, Any]:
    """Keyword arguments of the algorithm's constructor (everything but ``env``), from an rl-zoo3 entry."""
    kwargs = {key: value for key, value in hyperparams.items() if key not in RUN_KEYS}
    policy = kwargs.get("policy", "MlpPolicy")
    if "." in policy:
        kwargs["policy"] = import_object(policy)
    for key in SCHEDULE_KEYS:
        if key in kwargs:
            kwargs[key] = _schedule(key, kwargs[key])
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    if "policy_kwargs" in kwargs:
        kwargs["policy_kwargs"] = _evaluate_dict("policy_kwargs", kwargs["policy_kwargs"])
    noise = _action_noise(hyperparams, action_space)
    if noise is not None:
        kwargs["action_noise"] = noise
    return kwargs
