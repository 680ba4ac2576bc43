"""The task card: everything the suite knows about one task, in one record (issue 23).

A task is one env file plus one :class:`TaskCard`. :func:`register_task` registers the card's id with
Gymnasium and makes every consumer see it: the scripted baseline (``policies.scripted_policy``), the
hand schedule (``policies.hand_schedule``), the oracle's objective (``impedance-gym oracle``), the
hyperparameter folder (``impedance-gym train``), the benchmarks and the campaign reports all read the
card, never a table of their own. References to other packages are dotted strings
(``"package.module:name"``), so ``envs/`` never imports ``policies/`` or ``eval/``.

The shipped tasks' cards are in :mod:`impedance_gym.envs.tasks`, beside their env classes rather than
in their files, so that ``import impedance_gym`` registers every id without importing robosuite.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Iterator
from typing import Any, Literal

from ..control.exceptions import ImpedanceGymError

Backend = Literal["numpy", "robosuite"]
BACKENDS: tuple[Backend, ...] = ("numpy", "robosuite")
GROUP_NAMES_CARTESIAN = ("lateral", "vertical", "rotation")
"""The gain groups of a 6-D Cartesian arm task (x, y | z | rotation)."""
GROUP_NAMES_UNIT_MASS = ("axis",)
"""The gain group of a 1-D (UnitMass) task."""

_ID = re.compile(r"^[\w.-]+/[\w.-]+-v\d+$")
_DOTTED = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


class TaskCardError(ImpedanceGymError, ValueError):
    """A malformed task card, or a second card for a registered id (the message says which)."""


class UnknownTaskError(ImpedanceGymError, KeyError):
    """No task card is registered for this id."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


@dataclasses.dataclass(frozen=True)
class OracleCard:
    """What ``impedance-gym oracle`` needs to know about a contact task.

    Attributes:
        objective: the metric the selection maximises (or minimises), then the return.
        headline: the metrics that get a gap verdict (the first is the objective).
        force_ref_range: (low, high) N searched for a searched schedule's contact force target.
        contact_threshold: observed force (N) that starts a searched schedule's contact phase.
        gain_groups: the names of the gain groups the grid and the schedules set
            (:data:`GROUP_NAMES_CARTESIAN` or :data:`GROUP_NAMES_UNIT_MASS`).
        force_loop: further fixed ``ScheduleParams`` fields of a searched schedule's force loop, as (name,
            value) pairs (Wipe-v1: the loop adapts only the vertical K* and holds without contact).
    """

    objective: str
    headline: tuple[str, ...]
    force_ref_range: tuple[float, float]
    contact_threshold: float
    gain_groups: tuple[str, ...] = GROUP_NAMES_CARTESIAN
    force_loop: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if not self.headline or self.headline[0] != self.objective:
            raise TaskCardError(f"the headline metrics must start with the objective, got {self.headline!r}")
        low, high = self.force_ref_range
        if not 0.0 <= low < high:
            raise TaskCardError(f"force_ref_range must be 0 <= low < high, got {self.force_ref_range!r}")
        if not self.contact_threshold > 0.0:
            raise TaskCardError(f"contact_threshold must be positive, got {self.contact_threshold!r}")
        if not self.gain_groups:
            raise TaskCardError("gain_groups must name at least one group")


@dataclasses.dataclass(frozen=True)
class CampaignCard:
    """One campaign of a task: what is evaluated, where its runs live, and the budget stated beside it.

    Attributes:
        name: the campaign's key (``impedance-gym campaign-report NAME``; the results file's markers).
        agents: shipped agent names.
        runs: the ``impedance-gym train --out`` folder of their training runs.
        oracle: the ``impedance-gym oracle --out`` folder.
        eval_out: the evaluation's output folder.
        budget: the training budget, as stated in the report.
        episodes, seeds: n = episodes x len(seeds) evaluation episodes per agent.
        fixed_levels: ``eval --fixed-gains`` levels (none: the oracle's best fixed gains are the reference).
        reference: the row the paired differences are taken against.
        metric: the metric of the paired differences.
        target: the issue's target share of the oracle's gap, as the report states it.
    """

    name: str
    agents: tuple[str, ...]
    runs: str
    oracle: str
    eval_out: str
    budget: str
    episodes: int = 50
    seeds: tuple[int, ...] = (20, 21, 22)
    fixed_levels: tuple[str, ...] = ()
    reference: str = "oracle best fixed"
    metric: str = "success"
    target: str = "≥ 0.80 (issue 13)"


@dataclasses.dataclass(frozen=True)
class TaskCard:
    """One task's registration and everything the suite's tables used to hold about it.

    Attributes:
        id: the Gymnasium id, ``namespace/Name-vN``.
        entry_point: ``"module:Class"`` of the env.
        max_episode_steps: the episode length (the registration's time limit).
        backend: ``"numpy"`` (a body simulated in numpy, exact model) or ``"robosuite"`` (a MuJoCo arm).
        vector_entry_point: ``"module:Class"`` of a batched ``VectorEnv``, if it has one.
        scripted_policy: ``"module:Class"`` of its scripted baseline (a ``policies.ScriptedPolicy``).
        hand_schedule: ``"module:function"`` returning its hand-written ``ScheduleParams`` for an env.
        oracle: what the oracle needs, for a contact task (None: the oracle refuses the task).
        hyperparams: its hyperparameter folder: a name under ``impedance_gym/train/hyperparams`` (default: the
            id without its namespace), or an absolute path for a task defined outside the package.
        stock_robosuite_env: the stock robosuite env ``bench --envs`` compares it with (``"Wipe"``, ``"Door"``).
        bench_train: whether ``bench --train`` measures it by default.
        physics_check: whether ``physics-check`` measures its model sources (the robosuite-backed base tasks).
        campaigns: its campaigns, each regenerated by ``impedance-gym campaign-report NAME``.
        force_aware_trajectory: ``"module:Class"`` of its force-aware trajectory family (issue 27): a
            ``policies.ScriptedPolicy`` subclass built as ``Class(env, **params)``, every param with a default
            (CMA-ES's start), with a class attribute ``SEARCH_SPACE`` (param -> ``(low, high)`` or
            ``(low, high, "log")``); see :mod:`impedance_gym.policies.force_aware`. The oracle's fourth line
            searches it jointly with the fixed gains (None: the oracle runs its three scripted lines only).
    """

    id: str
    entry_point: str
    max_episode_steps: int
    backend: Backend
    vector_entry_point: str | None = None
    scripted_policy: str | None = None
    hand_schedule: str | None = None
    oracle: OracleCard | None = None
    hyperparams: str | None = None
    stock_robosuite_env: str | None = None
    bench_train: bool = False
    physics_check: bool = False
    campaigns: tuple[CampaignCard, ...] = ()
    force_aware_trajectory: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not _ID.match(self.id):
            raise TaskCardError(f"id must read 'namespace/Name-vN', got {self.id!r}")
        for field in ("entry_point", "vector_entry_point", "scripted_policy", "hand_schedule",
                      "force_aware_trajectory"):  # fmt: skip
            value = getattr(self, field)
            if value is not None and (not isinstance(value, str) or not _DOTTED.match(value)):
                raise TaskCardError(f"{self.id}: {field} must be a 'module:name' string, got {value!r}")
        steps = self.max_episode_steps
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise TaskCardError(f"{self.id}: max_episode_steps must be a positive integer, got {steps!r}")
        if self.backend not in BACKENDS:
            raise TaskCardError(f"{self.id}: backend must be one of {list(BACKENDS)}, got {self.backend!r}")
        names = [campaign.name for campaign in self.campaigns]
        if len(set(names)) != len(names):
            raise TaskCardError(f"{self.id}: campaign names repeat: {names}")

    @property
    def name(self) -> str:
        """The id without its namespace: ``impedance_gym/UnitMass-v0`` -> ``UnitMass-v0``."""
        return self.id.rsplit("/", 1)[-1]

    @property
    def hyperparams_folder(self) -> str:
        """:attr:`hyperparams`, or the id's name when unset."""
        return self.hyperparams or self.name


_CARDS: dict[str, TaskCard] = {}
_CLASS_CARDS: dict[type, TaskCard | None] = {}
""":func:`card_of_class`'s answers (UnitMass asks at every step), cleared whenever a card comes or goes."""


def register_task(card: TaskCard) -> TaskCard:
    """Register ``card``: its id with Gymnasium (time limit, episode-length wrapper, vector entry point) and
    the card for every consumer. Registering the same card again is a no-op.

    Raises:
        TaskCardError: ``card`` is not a :class:`TaskCard`, another card already holds its id, or one of its
            campaign names is another task's (nothing is registered then).
    """
    if not isinstance(card, TaskCard):
        raise TaskCardError(f"register_task takes a TaskCard, got {type(card).__name__}")
    existing = _CARDS.get(card.id)
    if existing is not None:
        if existing == card:
            return card
        raise TaskCardError(f"{card.id} is already registered with another card")
    taken = {campaign.name: other.id for other in _CARDS.values() for campaign in other.campaigns}
    for campaign in card.campaigns:
        if campaign.name in taken:
            raise TaskCardError(f"campaign {campaign.name!r} of {card.id} is already {taken[campaign.name]}'s")
    _register_with_gymnasium(card)
    _CARDS[card.id] = card
    _CLASS_CARDS.clear()
    return card


def unregister_task(env_id: str) -> None:
    """Remove ``env_id``'s card and its Gymnasium registration (for tests that register a task of their own).

    Raises:
        UnknownTaskError: no card holds ``env_id``.
    """
    import gymnasium

    task_card(env_id)
    del _CARDS[env_id]
    _CLASS_CARDS.clear()
    gymnasium.registry.pop(env_id, None)


def task_card(env_id: str) -> TaskCard:
    """The card registered for ``env_id``.

    Raises:
        UnknownTaskError: ``"no task card for 'x'; registered: [...]"``.
    """
    try:
        return _CARDS[env_id]
    except (KeyError, TypeError):
        raise UnknownTaskError(f"no task card for {env_id!r}; registered: {sorted(_CARDS)}") from None


def find_card(env_id: str | None) -> TaskCard | None:
    """The card registered for ``env_id``, or None."""
    return _CARDS.get(env_id) if isinstance(env_id, str) else None


def task_cards() -> tuple[TaskCard, ...]:
    """Every registered card, in registration order."""
    return tuple(_CARDS.values())


def campaigns() -> Iterator[tuple[TaskCard, CampaignCard]]:
    """``(task, campaign)`` for every campaign of every registered card."""
    for card in _CARDS.values():
        for campaign in card.campaigns:
            yield card, campaign


def card_of_class(env_class: type) -> TaskCard | None:
    """The card whose entry point is ``env_class`` or the nearest of its bases (None if no card names one)."""
    if env_class not in _CLASS_CARDS:
        by_entry_point: dict[str, TaskCard] = {}
        for card in _CARDS.values():  # the first card of an entry point wins, in registration order
            by_entry_point.setdefault(card.entry_point, card)
        names = (f"{cls.__module__}:{cls.__qualname__}" for cls in env_class.__mro__)
        _CLASS_CARDS[env_class] = next((by_entry_point[n] for n in names if n in by_entry_point), None)
    return _CLASS_CARDS[env_class]


EPISODE_LENGTH_WRAPPER = "impedance_gym.envs.episode_length:EpisodeLength"
"""Applied by ``gym.make`` outside the time limit: tells the env its ``max_episode_steps`` (episode_length.py)."""


def _register_with_gymnasium(card: TaskCard) -> None:
    import gymnasium
    from gymnasium.envs.registration import WrapperSpec

    if card.id in gymnasium.registry:
        return
    wrapper = WrapperSpec("EpisodeLength", EPISODE_LENGTH_WRAPPER, {})
    gymnasium.register(
        id=card.id,
        entry_point=card.entry_point,
        max_episode_steps=card.max_episode_steps,
        # Gymnasium forbids registered wrappers on an id with a vector entry point (UnitMass), which takes its
        # episode length as the argument ``episode_steps`` instead.
        additional_wrappers=() if card.vector_entry_point else (wrapper,),
        vector_entry_point=card.vector_entry_point,
    )
