"""Named slices of an observation vector, so that no consumer indexes it by magic numbers (``obs[21:27]``).

Every env exposes its layout as ``env.unwrapped.observation_layout``: the arm envs
(:func:`impedance_gym.envs.robosuite_env.arm_observation_layout`) and UnitMass. The arm envs also
name the entries of their task part (``env.unwrapped.task_observation_layout``, indices within
``obs[layout["task"]]``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ObservationLayout:
    """Consecutive named entries of a flat observation, in order; together they tile it exactly.

    Args:
        entries: ``(name, size)`` pairs, in the observation's order (sizes >= 0, names unique).

    Raises:
        ValueError: a repeated name or a negative size.
    """

    entries: tuple[tuple[str, int], ...]

    def __post_init__(self) -> None:
        names = [name for name, _ in self.entries]
        if len(set(names)) != len(names):
            raise ValueError(f"observation entry names must be unique, got {names}")
        for name, size in self.entries:
            if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 0:
                raise ValueError(f"observation entry {name!r} must have a size >= 0, got {size!r}")

    @property
    def size(self) -> int:
        """The observation's length."""
        return int(sum(size for _, size in self.entries))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.entries)

    def slices(self) -> dict[str, slice]:
        """Name -> slice of the observation, in order."""
        out, start = {}, 0
        for name, size in self.entries:
            out[name] = slice(start, start + int(size))
            start += int(size)
        return out

    def __getitem__(self, name: str) -> slice:
        """The slice of entry ``name``.

        Raises:
            KeyError: ``"no observation entry 'x'; entries: [...]"``.
        """
        slices = self.slices()
        if name not in slices:
            raise KeyError(f"no observation entry {name!r}; entries: {list(slices)}")
        return slices[name]

    def split(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """``obs`` (size,) cut into its named entries (views).

        Raises:
            ValueError: ``obs`` is not of length :attr:`size`.
        """
        obs = np.asarray(obs)
        if obs.shape != (self.size,):
            raise ValueError(f"observation must have shape ({self.size},), got {obs.shape}")
        return {name: obs[s] for name, s in self.slices().items()}
