"""Typed errors of training and launching (messages are asserted by the tests).

The errors about an agent's files (:class:`MissingCheckpointError`, :class:`InvalidHyperparamsError`) are
:mod:`impedance_gym.policies.artifacts`' own, re-exported here.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from ..control.exceptions import ImpedanceGymError
from ..policies.artifacts import AgentArtifactError, InvalidHyperparamsError, MissingCheckpointError

__all__ = [
    "AgentArtifactError",
    "ConfigMismatchError",
    "GainsModeError",
    "HyperparamsNotFoundError",
    "InvalidHyperparamsError",
    "MissingCheckpointError",
    "NoDefaultAlgoError",
    "RunExistsError",
    "ThreadSettingsError",
    "TrainingError",
    "UnknownAlgoError",
    "UnknownEnvError",
]


class TrainingError(ImpedanceGymError):
    """Base class of the errors the training tools raise on bad input."""


class UnknownEnvError(TrainingError, ValueError):
    """The environment id is not registered by impedance_gym."""

    def __init__(self, env_id: str, known: Iterable[str]) -> None:
        self.env_id = env_id
        super().__init__(f"unknown env id {env_id!r}; impedance_gym registers {sorted(known)}")


class UnknownAlgoError(TrainingError, ValueError):
    """The algorithm is not one the trainer supports."""

    def __init__(self, algo: str, known: Iterable[str]) -> None:
        self.algo = algo
        super().__init__(f"unknown algo {algo!r}; choose one of {sorted(known)}")


class NoDefaultAlgoError(TrainingError, ValueError):
    """``--algo`` was left out and no hyperparameter YAML of the environment says ``default: true``."""

    def __init__(self, env_id: str, folder: str, files: Iterable[str]) -> None:
        self.env_id, self.folder = env_id, folder
        super().__init__(
            f"no default algorithm for {env_id}: no YAML in {folder} says 'default: true' "
            f"(files: {sorted(files)}); pass --algo"
        )


class ThreadSettingsError(TrainingError, ValueError):
    """The run's thread settings cannot be honoured on this machine."""


class GainsModeError(TrainingError, ValueError):
    """The gains mode is not one of the four (docs/law.md)."""


class HyperparamsNotFoundError(TrainingError, FileNotFoundError):
    """No hyperparameter YAML ships for this environment and algorithm."""

    def __init__(self, env_id: str, algo: str, path: Path | str) -> None:
        self.env_id, self.algo, self.path = env_id, algo, str(path)
        super().__init__(f"no hyperparameters for {algo} on {env_id}: looked for {self.path}")


class RunExistsError(TrainingError, FileExistsError):
    """The output directory already holds a run, and ``--resume`` was not given."""

    def __init__(self, path: Path | str) -> None:
        self.path = str(path)
        super().__init__(f"{self.path} already holds a run (config.yaml); pass --resume, or choose another --out")


class ConfigMismatchError(TrainingError, ValueError):
    """``--resume`` was given options that contradict the saved run's configuration."""
