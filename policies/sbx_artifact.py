"""A path-free file format for the networks of a trained sbx agent (SAC, CrossQ): how they are shipped.

sbx's own ``save`` (SB3's) cloudpickles the policy, and with it flax/jax/optax code objects that name their
source files by absolute path (``/<venv>/site-packages/flax/linen/module.py``): such a ``model.zip`` loads
only in a venv at the same path. An exported sbx agent's ``model.zip`` is instead a zip of plain data::

    policy.json                  format, version, algo, sbx version, policy_kwargs, spaces' shapes and dtypes
    spaces/<name>.npy            observation_low/high, action_low/high (float arrays; inf allowed)
    actor/<collection>/<path>.npy  the actor's parameters (and, for CrossQ, its batch statistics)
    qf/<collection>/<path>.npy     the critics' parameters (and batch statistics)

No member is a pickle (every array is read with ``allow_pickle=False``). :func:`load_sbx_policy` rebuilds the
algorithm from ``policy_kwargs`` and the spaces (an env of the spaces alone, a replay buffer of one transition)
and puts the arrays into its networks: ``predict`` is then bit for bit the trained agent's. Optimiser moments,
the entropy coefficient, target critics and the replay buffer are not shipped (for acting, not for resuming:
resume from the run directory's SB3 checkpoints).
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from .artifacts import SBX_ALGOS, AgentArtifactError, algo_class

FORMAT = "impedance_gym.sbx_policy"
"""``policy.json``'s ``format``: tells this file from SB3's zips and from other projects' files."""

FORMAT_VERSION = 1
SPEC_MEMBER = "policy.json"
NETWORKS = ("actor", "qf")
"""The sbx policy's train states whose variables are shipped (``policy.actor_state``, ``policy.qf_state``)."""
_COLLECTIONS = ("params", "batch_stats")
_PLAIN = (str, int, float, bool, type(None))


class InvalidAgentFileError(AgentArtifactError, ValueError):
    """A model file that is not a shipped sbx policy of this format, or is corrupt (truncated, members missing,
    arrays of the wrong shape, another algorithm than its ``config.yaml`` names)."""


def is_sbx_artifact(path: Path | str) -> bool:
    """Whether ``path`` is a zip holding ``policy.json`` (this format; SB3's zips hold ``data`` instead)."""
    try:
        with zipfile.ZipFile(path) as archive:
            return SPEC_MEMBER in archive.namelist()
    except (zipfile.BadZipFile, OSError):
        return False


def _plain(value: Any, where: str) -> Any:
    """``value`` if it is JSON data (tuples become lists), else an :class:`InvalidAgentFileError`."""
    if isinstance(value, _PLAIN):
        return value
    if isinstance(value, (list, tuple)):
        return [_plain(item, f"{where}[{i}]") for i, item in enumerate(value)]
    if isinstance(value, dict) and all(isinstance(key, str) for key in value):
        return {key: _plain(item, f"{where}.{key}") for key, item in value.items()}
    raise InvalidAgentFileError(
        f"{where} = {value!r} is not plain data (numbers, strings, lists, dicts); an sbx agent is shipped only "
        "with policy_kwargs that a path-free file can hold"
    )


def _box(space: gym.Space, name: str) -> gym.spaces.Box:
    if not isinstance(space, gym.spaces.Box):
        raise InvalidAgentFileError(f"the {name} space must be a Box to ship an sbx agent, got {space}")
    return space


def _variables(state: Any) -> dict[str, dict[str, np.ndarray]]:
    """``{collection: {"a/b/kernel": array}}`` of a flax train state (``params``, and ``batch_stats`` if any)."""
    from flax.traverse_util import flatten_dict

    out = {}
    for collection in _COLLECTIONS:
        tree = getattr(state, collection, None)
        if tree is not None:
            out[collection] = {key: np.asarray(value) for key, value in flatten_dict(dict(tree), sep="/").items()}
    return out


def _npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, np.asarray(array), allow_pickle=False)
    return buffer.getvalue()


def save_sbx_policy(model: Any, algo: str, dest: Path | str) -> Path:
    """Write ``model`` (an sbx ``SAC`` or ``CrossQ``) to ``dest`` in this format.

    Args:
        model: the trained algorithm.
        algo: its name in :data:`~impedance_gym.policies.artifacts.SBX_ALGOS` (``"sbx_sac"``, ``"sbx_crossq"``).
        dest: the zip to write (replaced if it exists).

    Raises:
        InvalidAgentFileError: ``algo`` is not an sbx algorithm, a space is not a Box, or ``policy_kwargs`` hold
            objects (e.g. an activation function) that plain data cannot name.
    """
    if algo not in SBX_ALGOS:
        raise InvalidAgentFileError(f"{algo!r} is not an sbx algorithm ({sorted(SBX_ALGOS)})")
    import sbx

    observation_space = _box(model.observation_space, "observation")
    action_space = _box(model.action_space, "action")
    spec = {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "algo": algo,
        "sbx": getattr(sbx, "__version__", None),
        "policy_kwargs": _plain(dict(model.policy_kwargs or {}), "policy_kwargs"),
        "observation_space": {"shape": list(observation_space.shape), "dtype": str(observation_space.dtype)},
        "action_space": {"shape": list(action_space.shape), "dtype": str(action_space.dtype)},
    }
    members = {
        "spaces/observation_low.npy": observation_space.low,
        "spaces/observation_high.npy": observation_space.high,
        "spaces/action_low.npy": action_space.low,
        "spaces/action_high.npy": action_space.high,
    }
    for network in NETWORKS:
        for collection, arrays in _variables(getattr(model.policy, f"{network}_state")).items():
            members.update({f"{network}/{collection}/{key}.npy": value for key, value in arrays.items()})
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(dest, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(SPEC_MEMBER, json.dumps(spec, indent=2, sort_keys=True) + "\n")
        for name, array in members.items():
            archive.writestr(name, _npy(array))
    return dest


class _SpacesEnv(gym.Env):
    """An env that is only its spaces: what SB3 needs to build an algorithm that will not be trained."""

    def __init__(self, observation_space: gym.spaces.Box, action_space: gym.spaces.Box) -> None:
        self.observation_space = observation_space
        self.action_space = action_space

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        raise NotImplementedError("a stand-in env of a loaded sbx agent's spaces; it is never stepped")

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        raise NotImplementedError("a stand-in env of a loaded sbx agent's spaces; it is never stepped")


def _read(archive: zipfile.ZipFile, name: str, path: Path) -> np.ndarray:
    try:
        return np.load(io.BytesIO(archive.read(name)), allow_pickle=False)
    except KeyError as error:
        raise InvalidAgentFileError(f"{path}: member {name} is missing") from error
    except ValueError as error:  # a pickled or malformed array
        raise InvalidAgentFileError(f"{path}: member {name} is not a plain .npy array: {error}") from error


def read_spec(path: Path | str) -> dict[str, Any]:
    """``policy.json`` of the file at ``path``, checked for this format and version.

    Raises:
        InvalidAgentFileError: not a zip, no ``policy.json``, or another format or version.
    """
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive:
            raw = archive.read(SPEC_MEMBER)
    except zipfile.BadZipFile as error:
        raise InvalidAgentFileError(f"{path} is not a zip file (corrupt or truncated): {error}") from error
    except KeyError as error:
        raise InvalidAgentFileError(
            f"{path} holds no {SPEC_MEMBER}: not a shipped sbx policy (an SB3 zip or another file)"
        ) from error
    try:
        spec = json.loads(raw)
    except ValueError as error:
        raise InvalidAgentFileError(f"{path}: {SPEC_MEMBER} is not JSON: {error}") from error
    if not isinstance(spec, dict) or spec.get("format") != FORMAT:
        raise InvalidAgentFileError(f"{path}: format is {spec.get('format') if isinstance(spec, dict) else spec!r}, "
                                    f"expected {FORMAT!r}")  # fmt: skip
    if spec.get("version") != FORMAT_VERSION:
        version = spec.get("version")
        raise InvalidAgentFileError(f"{path}: format version {version!r}; this reader knows {FORMAT_VERSION}")
    return spec


def load_sbx_policy(path: Path | str, algo: str) -> Any:
    """The sbx algorithm saved at ``path`` by :func:`save_sbx_policy`, ready to ``predict``.

    Args:
        path: the zip.
        algo: the algorithm the agent's ``config.yaml`` names; the file must say the same.

    Raises:
        InvalidAgentFileError: not this format, another algorithm, members missing, or variables whose names,
            shapes or dtypes are not those of the networks that ``policy_kwargs`` build.
        MissingLearnerError: sbx is not installed.
    """
    path = Path(path)
    spec = read_spec(path)
    if spec.get("algo") != algo:
        raise InvalidAgentFileError(f"{path} holds a {spec.get('algo')!r} policy, but the agent's config says {algo!r}")
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            spaces = {
                kind: gym.spaces.Box(
                    low=_read(archive, f"spaces/{kind}_low.npy", path),
                    high=_read(archive, f"spaces/{kind}_high.npy", path),
                    dtype=np.dtype(spec[f"{kind}_space"]["dtype"]),
                )
                for kind in ("observation", "action")
            }
            stored = {
                name: _read(archive, name, path) for name in names if name.split("/", 1)[0] in NETWORKS
            }  # fmt: skip
    except (KeyError, TypeError, zipfile.BadZipFile) as error:
        raise InvalidAgentFileError(f"{path}: malformed sbx policy file: {error!r}") from error
    model = algo_class(algo)(
        "MlpPolicy",
        _SpacesEnv(spaces["observation"], spaces["action"]),
        buffer_size=1,
        learning_starts=0,
        policy_kwargs=dict(spec.get("policy_kwargs") or {}),
        seed=0,
        verbose=0,
    )
    import jax.numpy as jnp
    from flax.traverse_util import unflatten_dict

    for network in NETWORKS:
        state = getattr(model.policy, f"{network}_state")
        updates = {}
        for collection, template in _variables(state).items():
            prefix = f"{network}/{collection}/"
            keys = {name[len(prefix) : -len(".npy")] for name in stored if name.startswith(prefix)}
            if keys != set(template):
                raise InvalidAgentFileError(
                    f"{path}: {network} {collection} {sorted(keys)} are not the networks' {sorted(template)}"
                )
            arrays = {}
            for key, expected in template.items():
                array = stored[f"{prefix}{key}.npy"]
                if array.shape != expected.shape or array.dtype != expected.dtype:
                    raise InvalidAgentFileError(
                        f"{path}: {network}/{collection}/{key} is {array.dtype}{list(array.shape)}, the network's "
                        f"{expected.dtype}{list(expected.shape)}"
                    )
                arrays[key] = jnp.asarray(array)
            updates[collection] = unflatten_dict(arrays, sep="/")
        if network == "qf" and "params" in updates and hasattr(state, "target_params"):
            updates["target_params"] = updates["params"]
        setattr(model.policy, f"{network}_state", state.replace(**updates))
    model.env = None  # the stand-in is not an env to step
    return model
