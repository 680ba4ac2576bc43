"""Environments, their task cards and their robosuite adapter.

Every task is an env file plus a :class:`~impedance_gym.envs.task_card.TaskCard`
(:mod:`impedance_gym.envs.tasks` holds the shipped ones); :func:`register_envs` registers them.
"""

from __future__ import annotations

from typing import NamedTuple

from .task_card import (
    EPISODE_LENGTH_WRAPPER,
    CampaignCard,
    OracleCard,
    TaskCard,
    TaskCardError,
    UnknownTaskError,
    card_of_class,
    register_task,
    task_card,
    task_cards,
    unregister_task,
)
from .tasks import SHIPPED_TASKS


class EnvRegistration(NamedTuple):
    """A card's registration row: its Gymnasium id, string entry point, time limit and, if it has one, the
    entry point of its batched ``VectorEnv`` (``gym.make_vec(..., vectorization_mode="vector_entry_point")``)."""

    id: str
    entry_point: str
    max_episode_steps: int
    vector_entry_point: str | None = None


ENVIRONMENTS: tuple[EnvRegistration, ...] = tuple(
    EnvRegistration(card.id, card.entry_point, card.max_episode_steps, card.vector_entry_point)
    for card in SHIPPED_TASKS
)
"""The registration rows of the shipped tasks (:data:`~impedance_gym.envs.tasks.SHIPPED_TASKS`)."""


def registered_episode_steps(env_class: type) -> int | None:
    """The ``max_episode_steps`` of the card whose entry point is ``env_class`` or the nearest of its bases
    (None if no card names one): the one place a task's episode length is stated."""
    card = card_of_class(env_class)
    return None if card is None else card.max_episode_steps


def register_envs() -> None:
    """Register every shipped task with Gymnasium and the card registry (idempotent)."""
    for card in SHIPPED_TASKS:
        register_task(card)


__all__ = [
    "ENVIRONMENTS",
    "EPISODE_LENGTH_WRAPPER",
    "CampaignCard",
    "EnvRegistration",
    "OracleCard",
    "TaskCard",
    "TaskCardError",
    "UnknownTaskError",
    "register_envs",
    "register_task",
    "registered_episode_steps",
    "task_card",
    "task_cards",
    "unregister_task",
]
