"""Building the environments of a run: one env with its wrappers, the vectorised training envs, the eval env."""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym

from ..policies.artifacts import WrapperSpec, env_wrappers, make_wrapped_env
from .algos import normalize_kwargs
from .config import TrainConfig

MONITOR_KEYWORDS = ("is_success",)
"""``info`` entries the Monitor logs beside each episode's return and length."""


def make_env(
    env_id: str,
    env_kwargs: Mapping[str, Any],
    wrappers: Sequence[WrapperSpec] = (),
    monitor_file: Path | None = None,
) -> gym.Env:
    """``gym.make(env_id, **env_kwargs)``, wrapped by ``wrappers`` (innermost first), then by a Monitor if asked.

    The Monitor writes ``monitor_file`` + ``.monitor.csv``, appending if it exists, so a resumed run keeps its
    history (SB3 writes no header when appending).
    """
    env = make_wrapped_env(env_id, env_kwargs, wrappers)
    if monitor_file is not None:
        from stable_baselines3.common.monitor import Monitor

        exists = Path(f"{monitor_file}.monitor.csv").is_file()  # append without a second header
        env = Monitor(env, str(monitor_file), info_keywords=MONITOR_KEYWORDS, override_existing=not exists)
    return env


def env_factory(config: TrainConfig, monitor_file: Path | None = None) -> Callable[[], gym.Env]:
    """A picklable zero-argument constructor of one env of ``config`` (for SubprocVecEnv)."""
    return functools.partial(make_env, config.env_id, config.env_kwargs, env_wrappers(config.hyperparams), monitor_file)


def make_training_env(config: TrainConfig, monitor_dir: Path | None, normalize_stats: Path | None = None):
    """The training VecEnv: ``n_envs`` Monitors (SubprocVecEnv if n_envs > 1 and ``run.vec_env`` is ``"subproc"``,
    a ShardedVecEnv over ``run.processes`` processes if it is ``"sharded"``, else DummyVecEnv; or the env's
    batched VectorEnv under one VecMonitor, ``monitor/vector.monitor.csv``,
    if it is ``"vector"``), then VecNormalize if configured.

    Args:
        config: the run.
        monitor_dir: folder of the per-env monitor files (None: no Monitor files, episodes are still counted).
        normalize_stats: a saved VecNormalize to continue from (resume), or None for fresh statistics.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor, VecNormalize

    if monitor_dir is not None:
        monitor_dir.mkdir(parents=True, exist_ok=True)
    if config.run.vec_env == "vector":
        venv = VecMonitor(
            make_vector_env(config), None if monitor_dir is None else str(monitor_dir / "vector"), MONITOR_KEYWORDS
        )
    else:
        factories = [
            env_factory(config, None if monitor_dir is None else monitor_dir / f"env{i}") for i in range(config.n_envs)
        ]
        if config.run.vec_env == "sharded":
            from .sharded_vec_env import ShardedVecEnv

            venv = ShardedVecEnv(factories, processes=config.run.processes)
        elif config.n_envs > 1 and config.run.vec_env == "subproc":
            venv = SubprocVecEnv(factories)
        else:
            venv = DummyVecEnv(factories)
        if monitor_dir is None:
            venv = VecMonitor(venv, info_keywords=MONITOR_KEYWORDS)
    kwargs = normalize_kwargs(config.hyperparams)
    if kwargs is None:
        return venv
    if normalize_stats is not None:
        venv = VecNormalize.load(str(normalize_stats), venv)
        venv.training = True
        return venv
    return VecNormalize(venv, **kwargs)


def make_vector_env(config: TrainConfig):
    """The env's own batched VectorEnv of ``config.n_envs`` envs, as a stable-baselines3 VecEnv
    (:class:`~impedance_gym.train.vector_adapter.VectorEnvAdapter`)."""
    from gymnasium.vector import AutoresetMode

    venv = gym.make_vec(
        config.env_id,
        num_envs=config.n_envs,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP,  # SB3 resets in the step that ends an episode
        **config.env_kwargs,
    )
    from .vector_adapter import VectorEnvAdapter

    return VectorEnvAdapter(venv)


def make_eval_env(config: TrainConfig):
    """One env for evaluation, in a DummyVecEnv; with VecNormalize frozen (statistics synced from training).

    With ``run.vec_env == "vector"`` the episode statistics come from a VecMonitor, as in training, so that
    both stacks of VecEnv wrappers have the same depth (``sync_envs_normalization`` walks them in step).
    """
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

    factory = env_factory(config)
    if config.run.vec_env == "vector":
        venv = VecMonitor(DummyVecEnv([factory]), info_keywords=MONITOR_KEYWORDS)
    else:
        venv = DummyVecEnv([lambda: Monitor(factory(), info_keywords=MONITOR_KEYWORDS)])
    kwargs = normalize_kwargs(config.hyperparams)
    if kwargs is None:
        return venv
    return VecNormalize(venv, **{**kwargs, "norm_reward": False}, training=False)
