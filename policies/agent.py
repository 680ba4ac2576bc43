"""A trained agent loaded from disk: its policy, its observation normalisation and how to build its env.

:func:`load` takes either the name of a shipped agent (:func:`pretrained`
lists them; each is a folder ``policies/pretrained/<name>/`` written by
``impedance-gym train --export``) or the path of such a folder,
or the path of a run directory written by ``impedance-gym train`` (then
``snapshot`` picks its ``best``, ``final`` or latest ``checkpoints`` model).
"""

from __future__ import annotations

import pickle
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from .artifacts import (
    SBX_ALGOS,
    AgentSpec,
    MissingCheckpointError,
    algo_class,
    env_wrappers,
    make_wrapped_env,
    pretrained_root,
    read_snapshot,
)
from .sbx_artifact import load_sbx_policy

SNAPSHOT_DIRS = {"best": "best", "final": "final", "last": "checkpoints"}
"""``snapshot`` argument of :func:`load` for a run directory -> its folder."""


class AgentNotFoundError(MissingCheckpointError):
    """Neither a shipped agent of that name nor a folder at that path exists."""


def pretrained() -> list[str]:
    """Names of the shipped trained agents (folders of ``policies/pretrained/`` holding a ``model.zip``), sorted."""
    root = pretrained_root()
    if not root.is_dir():
        return []
    return sorted(path.name for path in root.iterdir() if (path / "model.zip").is_file())


class Agent:
    """A policy with its saved normalisation, and the environment it was trained on.

    Attributes:
        model: the stable-baselines3 algorithm (PPO, SAC or TD3), on the CPU.
        config: what the agent's ``config.yaml`` records (:class:`~impedance_gym.policies.artifacts.AgentSpec`).
        path: the model file loaded.
        normalizer: the saved VecNormalize (observation statistics), or None.
    """

    def __init__(self, model: Any, config: AgentSpec, path: Path, normalizer: Any | None = None) -> None:
        self.model = model
        self.config = config
        self.path = path
        self.normalizer = normalizer

    @property
    def env_id(self) -> str:
        return self.config.env_id

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The keyword arguments the agent was trained with (a copy)."""
        return dict(self.config.env_kwargs)

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` (one observation or a batch) as the policy saw it in training (clipped, normalised)."""
        if self.normalizer is None or not self.normalizer.norm_obs:
            return obs
        return self.normalizer.normalize_obs(obs)

    def predict(
        self,
        obs: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """The action for a raw observation of :meth:`make_env`'s env (one or a batch); SB3's signature."""
        return self.model.predict(self.normalize_obs(obs), state, episode_start, deterministic)

    def make_env(self, **overrides: Any) -> gym.Env:
        """A new env with the agent's id, keyword arguments and wrappers (``overrides`` update the kwargs)."""
        kwargs = {**self.config.env_kwargs, **overrides}
        return make_wrapped_env(self.env_id, kwargs, env_wrappers(self.config.hyperparams))

    def __repr__(self) -> str:
        return f"Agent({self.config.algo} on {self.env_id}, gains={self.config.gains!r}, path={str(self.path)!r})"


def _resolve(name_or_path: str | Path, snapshot: str) -> tuple[Path, Path, Path | None]:
    """(config file, model file, normalisation file or None) of an agent folder or a run directory."""
    names = pretrained()
    if isinstance(name_or_path, str) and name_or_path in names:
        folder = pretrained_root() / name_or_path
    else:
        folder = Path(name_or_path)
        if not folder.is_dir():
            raise AgentNotFoundError(
                f"no shipped agent named {str(name_or_path)!r} (shipped: {names}) and no folder", folder
            )
    config = folder / "config.yaml"
    if (folder / "model.zip").is_file() or not any((folder / d).is_dir() for d in SNAPSHOT_DIRS.values()):
        normalizer = folder / "vecnormalize.pkl"
        return config, folder / "model.zip", normalizer if normalizer.is_file() else None
    if snapshot not in SNAPSHOT_DIRS:
        raise ValueError(f"snapshot must be one of {list(SNAPSHOT_DIRS)}, got {snapshot!r}")
    directory = folder / SNAPSHOT_DIRS[snapshot]
    pointer = read_snapshot(directory)
    if pointer is None:
        raise MissingCheckpointError(f"the run has no {snapshot} model", directory / "snapshot.json")
    files = pointer["files"]
    normalizer = directory / files["vecnormalize"] if "vecnormalize" in files else None
    return config, directory / files["model"], normalizer


def agent_spec(name_or_path: str | Path, snapshot: str = "best") -> AgentSpec:
    """The recorded configuration of a shipped agent or a run folder, without loading its model.

    Raises:
        AgentNotFoundError: neither a shipped name nor a folder.
        MissingCheckpointError: the folder has no such snapshot or no config.yaml.
    """
    config, _, _ = _resolve(name_or_path, snapshot)
    if not config.is_file():
        raise MissingCheckpointError("the agent has no config.yaml", config)
    return AgentSpec.read(config)


def load(
    name_or_path: str | Path,
    snapshot: str = "best",
    device: str = "cpu",
    custom_objects: Mapping[str, Any] | None = None,
) -> Agent:
    """Load a trained agent.

    Args:
        name_or_path: a name from :func:`pretrained`, an exported agent folder, or a run directory.
        snapshot: for a run directory, ``"best"`` (by evaluation), ``"final"``, or ``"last"`` (latest checkpoint).
        device: torch device of the policy.
        custom_objects: passed to SB3's ``load`` (e.g. to replace schedules saved by another SB3 version).

    Raises:
        AgentNotFoundError: no such shipped agent and no such folder (a FileNotFoundError; the path is in the message).
        MissingCheckpointError: the folder lacks ``config.yaml``, the snapshot or its model file (a FileNotFoundError).
        InvalidAgentFileError: an exported sbx agent whose ``model.zip`` is corrupt or not
            :mod:`~impedance_gym.policies.sbx_artifact`'s format (a ValueError).
    """
    config_path, model_path, normalizer_path = _resolve(name_or_path, snapshot)
    config = AgentSpec.read(config_path)
    if not model_path.is_file():
        raise MissingCheckpointError("missing model file", model_path)
    if normalizer_path is not None and not normalizer_path.is_file():
        raise MissingCheckpointError("missing normalisation file", normalizer_path)
    if config.algo in SBX_ALGOS and model_path.parent == config_path.parent:
        # an exported sbx agent: plain arrays (policies.sbx_artifact), not SB3's pickles of venv paths
        model = load_sbx_policy(model_path, config.algo)
    else:  # SB3's zips, and an sbx run directory's snapshots (they resume, in the venv that wrote them)
        model = algo_class(config.algo).load(model_path, device=device, custom_objects=dict(custom_objects or {}))
    normalizer = None
    if normalizer_path is not None:
        with open(normalizer_path, "rb") as handle:
            normalizer = pickle.load(handle)  # a VecNormalize without its venv: statistics only
    return Agent(model, config, model_path, normalizer)
