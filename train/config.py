"""What a training run is: the environment, the algorithm, its hyperparameters and the run's own settings.

Hyperparameters live in one YAML file per environment and algorithm, shipped
as package data: ``impedance_gym/train/hyperparams/<Name>/<algo>.yml``, where
``<Name>`` is the id without its namespace (``UnitMass-v0``). A new task plugs
in by adding its folder. (Folder names with a dash are not Python identifiers,
so setuptools does not mistake them for packages.) Each file has two sections:

* ``hyperparams``: one rl-zoo3 entry, in rl-zoo3's format (``n_timesteps``,
  ``policy``, ``n_envs``, ``normalize``, ``env_kwargs``, ``env_wrapper``,
  ``noise_type``/``noise_std``, ``lin_<x>`` schedules, ``policy_kwargs``,
  then the algorithm's keyword arguments). ``python -m rl_zoo3.train`` reads
  the same entry (:mod:`impedance_gym.train.zoo`), so both trainers agree.
* ``run``: ``impedance-gym train``'s own settings (:class:`RunSettings`).

and optionally ``default: true``: exactly one file per environment carries it, and its algorithm is the
environment's default (``impedance-gym train --env ID`` without ``--algo``; :func:`default_algo`).

A run's configuration (:class:`TrainConfig`) is these, resolved and with the
command line's overrides applied; it is written beside the run's outputs.
"""

from __future__ import annotations

import copy
import dataclasses
import os
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from ..envs import task_card, task_cards
from ..envs.action_space import GAINS_MODES
from ..policies.artifacts import ALGOS
from .exceptions import (
    GainsModeError,
    HyperparamsNotFoundError,
    InvalidHyperparamsError,
    NoDefaultAlgoError,
    ThreadSettingsError,
    UnknownAlgoError,
    UnknownEnvError,
)

HYPERPARAMS_DIR = "hyperparams"
"""Folder of the hyperparameter YAMLs inside the ``impedance_gym.train`` package."""

VEC_ENVS = ("subproc", "dummy", "sharded", "vector")
"""Vectorisation of the training envs (``RunSettings.vec_env``); ``"sharded"`` splits them over
``RunSettings.processes`` processes (:class:`~impedance_gym.train.sharded_vec_env.ShardedVecEnv`);
``"vector"`` is the env's own batched ``VectorEnv`` (``gym.make_vec(..., vectorization_mode="vector_entry_point")``),
for ids that register one."""

SECTIONS = ("hyperparams", "run", "default")
"""Top-level keys of a hyperparameter YAML."""

ZOO_ONLY_KEYS = frozenset({"frame_stack", "callback", "vec_env_wrapper"})
"""rl-zoo3 keys this trainer does not implement (a file that uses them is rejected, not half-honoured)."""


@dataclasses.dataclass(frozen=True)
class RunSettings:
    """Settings of ``impedance-gym train`` itself, not of the algorithm.

    Frequencies count environment steps summed over the vectorised envs (the
    ``num_timesteps`` of stable-baselines3), not calls of the callback.

    Attributes:
        eval_freq: evaluate every this many steps (0: never).
        n_eval_episodes: episodes per evaluation.
        checkpoint_freq: write a checkpoint every this many steps (0: never); a
            run killed with SIGKILL loses at most this many steps.
        keep_checkpoints: checkpoints kept on disk (the oldest are deleted).
        torch_threads: torch intra-op threads (small MLPs run fastest on 1); at most the CPUs this
            process may run on (:func:`check_threads`).
        device: torch device of the algorithm.
        vec_env: ``"subproc"`` (one process per env when n_envs > 1), ``"dummy"`` (all in this process:
            faster for cheap envs, where the pipes cost more than the physics), ``"sharded"`` (the envs split
            over ``processes`` processes, this one included, several envs each) or ``"vector"`` (the env's
            own numpy-batched VectorEnv, for ids that register one: UnitMass-v0).
        processes: with ``vec_env: sharded``, the processes that step envs, this one included; at most the
            CPUs this process may run on and at most ``n_envs``.
        demo_episodes: episodes of the task's scripted baseline at the fixed gains put in the replay buffer
            before learning (off-policy algorithms; 0: none; :mod:`~impedance_gym.train.demonstrations`).
        demo_ratio: the share of each batch drawn from those demonstrations (RLPD: 0.5).
    """

    eval_freq: int = 10_000
    n_eval_episodes: int = 10
    checkpoint_freq: int = 10_000
    keep_checkpoints: int = 2
    torch_threads: int = 1
    device: str = "cpu"
    vec_env: str = "subproc"
    processes: int = 2
    demo_episodes: int = 0
    demo_ratio: float = 0.5

    def __post_init__(self) -> None:
        for field in ("eval_freq", "checkpoint_freq", "demo_episodes"):
            _check_int(field, getattr(self, field), minimum=0)
        for field in ("n_eval_episodes", "keep_checkpoints", "torch_threads", "processes"):
            _check_int(field, getattr(self, field), minimum=1)
        if not isinstance(self.device, str):
            raise InvalidHyperparamsError(f"run setting device must be a string, got {self.device!r}")
        if self.vec_env not in VEC_ENVS:
            raise InvalidHyperparamsError(f"run setting vec_env must be one of {list(VEC_ENVS)}, got {self.vec_env!r}")
        ratio = self.demo_ratio
        if isinstance(ratio, bool) or not isinstance(ratio, (int, float)) or not 0.0 <= ratio <= 1.0:
            raise InvalidHyperparamsError(f"run setting demo_ratio must be a number in [0, 1], got {ratio!r}")

    @classmethod
    def from_mapping(cls, spec: Mapping[str, Any] | None, where: str) -> RunSettings:
        """Settings from a YAML ``run`` section; unknown keys raise :class:`InvalidHyperparamsError`."""
        spec = dict(spec or {})
        unknown = sorted(set(spec) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            valid = [f.name for f in dataclasses.fields(cls)]
            raise InvalidHyperparamsError(f"{where}: unknown run settings {unknown}; valid keys are {valid}")
        return cls(**spec)


def _check_int(name: str, value: object, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise InvalidHyperparamsError(f"{name} must be an integer >= {minimum}, got {value!r}")


def available_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the platform has one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def check_threads(settings: RunSettings) -> RunSettings:
    """``settings`` if its thread count can be honoured here, else :class:`ThreadSettingsError`.

    torch would silently oversubscribe the cores with more intra-op threads than CPUs (and slow every
    env process down with it); the error says so before any env is built.
    """
    cpus = available_cpus()
    if settings.torch_threads > cpus:
        raise ThreadSettingsError(
            f"torch_threads={settings.torch_threads} cannot be honoured: this process may run on {cpus} CPUs"
        )
    if settings.vec_env == "sharded" and settings.processes > cpus:
        raise ThreadSettingsError(
            f"processes={settings.processes} cannot be honoured: this process may run on {cpus} CPUs"
        )
    return settings


def env_ids() -> tuple[str, ...]:
    """Every id with a registered task card (the shipped ones and any :func:`~impedance_gym.envs.register_task`
    added)."""
    return tuple(card.id for card in task_cards())


def check_env_id(env_id: str) -> str:
    """``env_id`` if impedance_gym registers it, else :class:`UnknownEnvError`."""
    if env_id not in env_ids():
        raise UnknownEnvError(env_id, env_ids())
    return env_id


def check_algo(algo: str) -> str:
    """``algo`` (lower-cased) if it is one of :data:`ALGOS`, else :class:`UnknownAlgoError`."""
    if not isinstance(algo, str) or algo.lower() not in ALGOS:
        raise UnknownAlgoError(str(algo), ALGOS)
    return algo.lower()


def check_gains(gains: str) -> str:
    """``gains`` if it is a gains mode, else :class:`GainsModeError` (same message as the environments')."""
    if not isinstance(gains, str) or gains not in GAINS_MODES:
        raise GainsModeError(f"gains must be one of {list(GAINS_MODES)}, got {gains!r}")
    return gains


def env_name(env_id: str) -> str:
    """The id without its namespace: ``impedance_gym/UnitMass-v0`` -> ``UnitMass-v0``."""
    return env_id.rsplit("/", 1)[-1]


def hyperparams_path(env_id: str, algo: str) -> str:
    """Where the YAML for ``env_id`` and ``algo`` is looked for: relative to the ``impedance_gym.train`` package
    (``hyperparams/<folder>/<algo>.yml``, the folder from the task card), or absolute for a card that gives one."""
    folder = task_card(env_id).hyperparams_folder
    return f"{folder if os.path.isabs(folder) else f'{HYPERPARAMS_DIR}/{folder}'}/{algo}.yml"


def recorded_hyperparams_file(env_id: str, algo: str) -> str:
    """The YAML of ``env_id`` and ``algo`` as a run records it (``TrainConfig.hyperparams_file``): relative to the
    ``impedance_gym`` package, e.g. ``train/hyperparams/Door-v0/sac.yml``, so no machine's path ships (absolute
    for a task card whose folder is outside the package)."""
    path = hyperparams_path(env_id, algo)
    return path if os.path.isabs(path) else f"train/{path}"


def resolve_hyperparams_file(recorded: str) -> Path:
    """The file a recorded ``hyperparams_file`` names: a package-relative one (what runs record) under this
    installation of ``impedance_gym``; an absolute one (runs recorded before the change) unchanged."""
    path = Path(recorded)
    if path.is_absolute():
        return path
    return Path(str(resources.files("impedance_gym"))).joinpath(*path.parts)


def read_hyperparams_file(env_id: str, algo: str) -> tuple[dict[str, Any], dict[str, Any], str]:
    """``(hyperparams, run, location)`` from the shipped YAML of ``env_id`` and ``algo``.

    Raises:
        UnknownEnvError, UnknownAlgoError: bad id or algorithm.
        HyperparamsNotFoundError: no such file (the message gives the path looked for).
        InvalidHyperparamsError: the file is not a mapping with a ``hyperparams`` section.
    """
    env_id, algo = check_env_id(env_id), check_algo(algo)
    resource = hyperparams_folder(env_id).joinpath(f"{algo}.yml")
    location = str(resource)
    if not resource.is_file():
        raise HyperparamsNotFoundError(env_id, algo, location)
    content = _load_yaml(resource, location)
    unknown = sorted(set(content) - set(SECTIONS))
    if unknown:
        raise InvalidHyperparamsError(f"{location}: unknown sections {unknown}; valid ones are {list(SECTIONS)}")
    hyperparams = content["hyperparams"]
    for key in ("n_timesteps", "policy"):
        if key not in hyperparams:
            raise InvalidHyperparamsError(f"{location}: hyperparams must set {key!r} (rl-zoo3 requires it)")
    used = sorted(ZOO_ONLY_KEYS & set(hyperparams))
    if used:
        raise InvalidHyperparamsError(f"{location}: rl-zoo3 keys {used} are not supported by impedance-gym train")
    return hyperparams, dict(content.get("run") or {}), location


def _load_yaml(resource: Any, location: str) -> dict[str, Any]:
    content = yaml.safe_load(resource.read_text(encoding="utf-8"))
    if not isinstance(content, dict) or not isinstance(content.get("hyperparams"), dict):
        raise InvalidHyperparamsError(f"{location}: expected a mapping with a 'hyperparams' section")
    if not isinstance(content.get("default", False), bool):
        raise InvalidHyperparamsError(f"{location}: default must be true or false, got {content['default']!r}")
    return content


def hyperparams_folder(env_id: str) -> Any:
    """The folder of ``env_id``'s YAMLs, from its task card: an ``importlib.resources`` Traversable inside the
    package, or a :class:`~pathlib.Path` for a card that gives an absolute folder."""
    folder = task_card(env_id).hyperparams_folder
    if os.path.isabs(folder):
        return Path(folder)
    return resources.files("impedance_gym.train").joinpath(HYPERPARAMS_DIR).joinpath(folder)


def default_algo(env_id: str) -> str:
    """The algorithm whose YAML for ``env_id`` says ``default: true``.

    Raises:
        UnknownEnvError: bad id.
        NoDefaultAlgoError: no shipped YAML of ``env_id`` says ``default: true``.
        InvalidHyperparamsError: more than one does, or a file is malformed.
    """
    env_id = check_env_id(env_id)
    folder = hyperparams_folder(env_id)
    files = (
        sorted((f for f in folder.iterdir() if f.name.endswith(".yml")), key=lambda f: f.name)
        if folder.is_dir()
        else []
    )
    marked = [f.name[: -len(".yml")] for f in files if _load_yaml(f, str(f)).get("default", False)]
    if len(marked) > 1:
        raise InvalidHyperparamsError(f"{folder}: several files say 'default: true': {marked}; exactly one may")
    if not marked:
        raise NoDefaultAlgoError(env_id, str(folder), [f.name for f in files])
    return check_algo(marked[0])


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything that defines one training run (written to ``config.yaml`` beside its outputs).

    Attributes:
        env_id: a registered impedance_gym id.
        algo: one of :data:`ALGOS`.
        gains: the gains mode, passed to the environment as ``gains``.
        seed: seed of the algorithm and of the environments (env i gets ``seed + i``).
        steps: total environment steps, summed over the envs.
        n_envs: number of vectorised environments (in which processes they step: ``run.vec_env``).
        env_kwargs: keyword arguments of ``gym.make`` (they include ``gains``).
        hyperparams: the rl-zoo3 entry, with ``n_timesteps``/``n_envs``/``env_kwargs`` set to the values above.
        run: this trainer's settings.
        hyperparams_file: the YAML the hyperparameters came from, relative to the ``impedance_gym`` package
            (:func:`recorded_hyperparams_file`; :func:`resolve_hyperparams_file` gives the file).
    """

    env_id: str
    algo: str
    gains: str
    seed: int
    steps: int
    n_envs: int
    env_kwargs: dict[str, Any]
    hyperparams: dict[str, Any]
    run: RunSettings
    hyperparams_file: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Plain data for YAML (``from_dict`` inverts it)."""
        return copy.deepcopy(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrainConfig:
        data = copy.deepcopy(dict(data))
        data["run"] = RunSettings(**data.get("run", {}))
        return cls(**data)

    def replace(self, **changes: Any) -> TrainConfig:
        return dataclasses.replace(self, **changes)


def resolve_config(
    env_id: str,
    algo: str | None = None,
    gains: str = "variable_kd",
    seed: int = 0,
    steps: int | None = None,
    n_envs: int | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    hyperparams: Mapping[str, Any] | None = None,
    run: Mapping[str, Any] | None = None,
) -> TrainConfig:
    """The configuration of one run: the shipped YAML with these overrides.

    Args:
        env_id, gains: see :class:`TrainConfig`.
        algo: one of :data:`ALGOS`; None takes the environment's default (:func:`default_algo`).
        seed: integer seed.
        steps: total environment steps; None takes the YAML's ``n_timesteps``.
        n_envs: None takes the YAML's ``n_envs`` (default 1).
        env_kwargs: merged over the YAML's ``env_kwargs``; ``gains`` always wins.
        hyperparams: merged over the YAML's hyperparameters (rl-zoo3 keys).
        run: merged over the YAML's ``run`` section.

    Raises:
        UnknownEnvError, UnknownAlgoError, GainsModeError, HyperparamsNotFoundError, InvalidHyperparamsError,
        NoDefaultAlgoError, ThreadSettingsError.
    """
    env_id = check_env_id(env_id)
    algo = default_algo(env_id) if algo is None else check_algo(algo)
    gains = check_gains(gains)
    file_hyperparams, file_run, location = read_hyperparams_file(env_id, algo)
    merged = {**copy.deepcopy(file_hyperparams), **copy.deepcopy(dict(hyperparams or {}))}
    if "env_kwargs" in (hyperparams or {}) and "gains" in (hyperparams or {})["env_kwargs"]:
        raise InvalidHyperparamsError("set the gains mode with gains=..., not in env_kwargs")
    kwargs = {**dict(merged.get("env_kwargs") or {}), **dict(env_kwargs or {}), "gains": gains}
    steps = int(merged["n_timesteps"]) if steps is None else steps
    n_envs = int(merged.get("n_envs", 1)) if n_envs is None else n_envs
    _check_int("seed", seed, minimum=0)
    _check_int("steps", steps, minimum=1)
    _check_int("n_envs", n_envs, minimum=1)
    merged.update(n_timesteps=steps, n_envs=n_envs, env_kwargs=kwargs)
    settings = check_threads(RunSettings.from_mapping({**file_run, **dict(run or {})}, location))
    if settings.vec_env == "vector":
        check_vector_env(env_id, merged, location)
    if settings.vec_env == "sharded" and settings.processes > n_envs:
        raise InvalidHyperparamsError(
            f"{location}: vec_env 'sharded' with processes={settings.processes} needs n_envs >= processes, got {n_envs}"
        )
    if settings.demo_episodes:
        if algo == "ppo":
            raise InvalidHyperparamsError(f"{location}: demo_episodes needs an off-policy algorithm, not ppo")
        from .demonstrations import check_demonstration_source

        check_demonstration_source(env_id)  # before any env is built
    return TrainConfig(
        env_id=env_id,
        algo=algo,
        gains=gains,
        seed=seed,
        steps=steps,
        n_envs=n_envs,
        env_kwargs=kwargs,
        hyperparams=merged,
        run=settings,
        hyperparams_file=recorded_hyperparams_file(env_id, algo),
    )


def check_vector_env(env_id: str, hyperparams: Mapping[str, Any], where: str) -> None:
    """:class:`InvalidHyperparamsError` unless ``env_id`` registers a vector entry point and ``hyperparams``
    ask for no per-env wrapper (a ``VectorEnv`` steps all its envs in one call: there is no single env to wrap)."""
    import gymnasium

    from ..envs import register_envs

    register_envs()
    if gymnasium.spec(env_id).vector_entry_point is None:
        raise InvalidHyperparamsError(f"{where}: vec_env 'vector' needs a vector entry point, and {env_id} has none")
    if hyperparams.get("env_wrapper"):
        raise InvalidHyperparamsError(f"{where}: vec_env 'vector' cannot apply env_wrapper (no single env to wrap)")


def read_config(path: Path) -> TrainConfig:
    """The :class:`TrainConfig` saved as ``path`` (a run's ``config.yaml``)."""
    return TrainConfig.from_dict(yaml.safe_load(Path(path).read_text(encoding="utf-8")))


def write_yaml(path: Path, data: Any) -> None:
    """Write ``data`` as YAML, atomically (a temporary file, then a rename)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    tmp.replace(path)
