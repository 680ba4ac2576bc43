"""The on-disk format of a trained agent: :mod:`impedance_gym.train` writes it, :func:`~impedance_gym.policies.load`
reads it.

It lives here, below both, so that training and evaluation depend on
``policies`` and never the reverse. An agent is a folder with:

* ``config.yaml``: the run's configuration; :class:`AgentSpec` is the part an
  agent needs (env id, keyword arguments, wrappers, algorithm, gains mode);
* a model (``model.zip`` when exported, else ``<snapshot>/snapshot.json``
  naming ``step_<n>_model.zip``) and, if the run normalised, its VecNormalize.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
from collections.abc import Callable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import gymnasium as gym
import yaml

from ..control.exceptions import ImpedanceGymError

SNAPSHOT_FILE = "snapshot.json"
"""Pointer of a snapshot folder (checkpoints/, best/, final/): ``{"timesteps", "files", ...}``, written last."""

ALGOS = ("ppo", "sac", "td3", "sbx_sac", "sbx_crossq")
"""The algorithms a run may use: stable-baselines3's (torch) and sbx's SAC and CrossQ (SB3's API in JAX, whose
fused updates keep up with the arm envs: issue 24, ``impedance-gym bench --learner``)."""

SBX_ALGOS = {"sbx_sac": "SAC", "sbx_crossq": "CrossQ"}
"""The sbx algorithms of :data:`ALGOS` -> their class in ``sbx``."""

XLA_ONE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
"""XLA flags set before sbx first imports JAX (unless ``XLA_FLAGS`` is set already): one thread, as torch has one
(``RunSettings.torch_threads``), so the learner does not crowd the env processes off a 2-core machine."""

WrapperSpec = tuple[Callable[..., gym.Env], dict[str, Any]]


class AgentArtifactError(ImpedanceGymError):
    """Base class of the errors about an agent's files and recorded configuration."""


class MissingCheckpointError(AgentArtifactError, FileNotFoundError):
    """A checkpoint or saved agent that should be on disk is not there."""

    def __init__(self, what: str, path: Path | str) -> None:
        self.path = str(path)
        super().__init__(f"{what}: {self.path} does not exist")


class InvalidHyperparamsError(AgentArtifactError, ValueError):
    """A hyperparameter file or override cannot be used (unknown key, wrong type, unsupported rl-zoo feature)."""


def pretrained_root() -> Path:
    """The ``pretrained/`` folder of the ``impedance_gym.policies`` package (the shipped agents)."""
    return Path(str(resources.files("impedance_gym.policies").joinpath("pretrained")))


def read_snapshot(directory: Path) -> dict[str, Any] | None:
    """The pointer ``{"timesteps": int, "files": {kind: name}, ...}`` of ``directory``, or None if there is none."""
    path = Path(directory) / SNAPSHOT_FILE
    if not path.is_file():
        return None
    return json.loads(path.read_text(encoding="utf-8"))


class MissingLearnerError(AgentArtifactError, ImportError):
    """The library of an algorithm in :data:`ALGOS` is not installed (sbx: ``pip install sbx-rl``)."""


def one_xla_thread() -> None:
    """Set ``XLA_FLAGS`` to :data:`XLA_ONE_THREAD` before JAX is first imported (a flag set already wins; once JAX
    is loaded, XLA has read its flags and this does nothing)."""
    import os
    import sys

    if "jax" not in sys.modules:
        os.environ.setdefault("XLA_FLAGS", XLA_ONE_THREAD)


def algo_class(algo: str) -> type:
    """The class of ``algo``: stable-baselines3's ``PPO``, ``SAC``, ``TD3``, or sbx's ``SAC`` / ``CrossQ``
    (``"sbx_sac"``, ``"sbx_crossq"``); all have SB3's API (``learn``, ``predict``, ``save``/``load``).

    Raises:
        MissingLearnerError: an sbx algorithm without sbx installed.
    """
    if algo in SBX_ALGOS:
        one_xla_thread()
        try:
            import sbx
        except ImportError as error:
            raise MissingLearnerError(
                f"{algo} needs sbx (SB3's API in JAX), a dependency of impedance_gym: pip install sbx-rl ({error})"
            ) from error
        return getattr(sbx, SBX_ALGOS[algo])
    import stable_baselines3

    return {"ppo": stable_baselines3.PPO, "sac": stable_baselines3.SAC, "td3": stable_baselines3.TD3}[algo]


def import_object(path: str) -> Any:
    """``"package.module.Name"`` -> the object (also accepts ``"package.module:Name"``)."""
    module, _, name = path.replace(":", ".").rpartition(".")
    if not module:
        raise InvalidHyperparamsError(f"expected a dotted path 'module.Name', got {path!r}")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as error:
        raise InvalidHyperparamsError(f"cannot import {path!r}: {error}") from error


def env_wrappers(hyperparams: Mapping[str, Any]) -> list[WrapperSpec]:
    """The rl-zoo3 ``env_wrapper`` entry as ``[(callable, kwargs), ...]``, innermost first."""
    spec = hyperparams.get("env_wrapper")
    if spec is None:
        return []
    items = spec if isinstance(spec, list) else [spec]
    wrappers: list[WrapperSpec] = []
    for item in items:
        if isinstance(item, str):
            wrappers.append((import_object(item), {}))
        elif isinstance(item, dict) and len(item) == 1:
            ((name, kwargs),) = item.items()
            wrappers.append((import_object(name), dict(kwargs or {})))
        else:
            raise InvalidHyperparamsError(
                f"env_wrapper entries must be 'module.Class' or {{'module.Class': kwargs}}, got {item!r}"
            )
    return wrappers


def make_wrapped_env(env_id: str, env_kwargs: Mapping[str, Any], wrappers: Sequence[WrapperSpec] = ()) -> gym.Env:
    """``gym.make(env_id, **env_kwargs)``, wrapped by ``wrappers`` (innermost first)."""
    env = gym.make(env_id, **dict(env_kwargs))
    for wrapper, kwargs in wrappers:
        env = wrapper(env, **kwargs)
    return env


@dataclasses.dataclass(frozen=True)
class AgentSpec:
    """What an agent needs from its run's ``config.yaml``.

    Attributes:
        env_id: the registered id it was trained on.
        algo: one of :data:`ALGOS`.
        gains: the gains mode it was trained in.
        seed: the run's seed.
        env_kwargs: the ``gym.make`` keyword arguments (they include ``gains``).
        hyperparams: the rl-zoo3 entry (its ``env_wrapper`` rebuilds the wrappers).
    """

    env_id: str
    algo: str
    gains: str
    seed: int
    env_kwargs: dict[str, Any]
    hyperparams: dict[str, Any]

    @classmethod
    def read(cls, path: Path) -> AgentSpec:
        """The spec in ``path`` (a ``config.yaml``).

        Raises:
            MissingCheckpointError: no such file.
            InvalidHyperparamsError: a required entry is missing or the algorithm is unknown.
        """
        path = Path(path)
        if not path.is_file():
            raise MissingCheckpointError("not an agent or run folder (no config.yaml)", path)
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        missing = [field.name for field in dataclasses.fields(cls) if field.name not in data]
        if missing:
            raise InvalidHyperparamsError(f"{path}: missing entries {missing}")
        if data["algo"] not in ALGOS:
            raise InvalidHyperparamsError(f"{path}: unknown algo {data['algo']!r}; expected one of {list(ALGOS)}")
        return cls(**{field.name: data[field.name] for field in dataclasses.fields(cls)})
