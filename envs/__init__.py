"""Environments and their robosuite adapter."""

from __future__ import annotations

from functools import cache
from typing import NamedTuple


class EnvRegistration(NamedTuple):
    """One row of :data:`ENVIRONMENTS`: a Gymnasium id, its string entry point, its time limit and, if it has
    one, the entry point of its batched ``VectorEnv``
    (``gym.make_vec(..., vectorization_mode="vector_entry_point")``)."""

    id: str
    entry_point: str
    max_episode_steps: int
    vector_entry_point: str | None = None


ENVIRONMENTS: tuple[EnvRegistration, ...] = (
    EnvRegistration(
        "impedance_gym/UnitMass-v0",
        "impedance_gym.envs.unit_mass_v0:UnitMassEnv",
        60,
        "impedance_gym.envs.unit_mass_v0_vector:UnitMassVectorEnv",
    ),
    EnvRegistration(
        "impedance_gym/UnitMass-v1",
        "impedance_gym.envs.unit_mass_v1:UnitMassV1Env",
        80,
        "impedance_gym.envs.unit_mass_v1_vector:UnitMassV1VectorEnv",
    ),
    EnvRegistration("impedance_gym/Reach-v0", "impedance_gym.envs.reach_v0:ReachEnv", 100),
    EnvRegistration("impedance_gym/Door-v0", "impedance_gym.envs.door_v0:DoorEnv", 150),
    EnvRegistration("impedance_gym/Wipe-v0", "impedance_gym.envs.wipe_v0:WipeEnv", 200),
    EnvRegistration("impedance_gym/Wipe-v1", "impedance_gym.envs.wipe_v1:WipeV1Env", 200),
    EnvRegistration("impedance_gym/PegInHole-v0", "impedance_gym.envs.peg_in_hole_v0:PegInHoleEnv", 100),
    EnvRegistration("impedance_gym/PegInHole-v1", "impedance_gym.envs.peg_in_hole_v1:PegInHoleV1Env", 170),
)
"""Every environment impedance_gym registers (add a row per new task file)."""


@cache
def registered_episode_steps(env_class: type) -> int | None:
    """The ``max_episode_steps`` of the :data:`ENVIRONMENTS` row whose entry point is ``env_class`` or the nearest
    of its bases (None if no row names one): the one place a task's episode length is stated."""
    for cls in env_class.__mro__:
        for row in ENVIRONMENTS:
            if row.entry_point == f"{cls.__module__}:{cls.__qualname__}":
                return row.max_episode_steps
    return None


EPISODE_LENGTH_WRAPPER = "impedance_gym.envs.episode_length:EpisodeLength"
"""Applied by ``gym.make`` outside the time limit: tells the env its ``max_episode_steps`` (episode_length.py)."""


def register_envs() -> None:
    """Register every impedance_gym environment with Gymnasium (idempotent: registered ids are skipped)."""
    import gymnasium
    from gymnasium.envs.registration import WrapperSpec

    wrapper = WrapperSpec("EpisodeLength", EPISODE_LENGTH_WRAPPER, {})
    for row in ENVIRONMENTS:
        if row.id not in gymnasium.registry:
            gymnasium.register(
                id=row.id,
                entry_point=row.entry_point,
                max_episode_steps=row.max_episode_steps,
                # Gymnasium forbids registered wrappers on an id with a vector entry point (UnitMass-v0), which
                # takes its episode length as the argument ``episode_steps`` instead.
                additional_wrappers=() if row.vector_entry_point else (wrapper,),
                vector_entry_point=row.vector_entry_point,
            )
