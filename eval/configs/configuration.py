"""Configurations to compare (learned gains, fixed gains, scripted baselines) and their rollouts.

A :class:`Configuration` is a policy plus how to build its env (its :meth:`~Configuration.build`):

* :class:`AgentConfiguration` — a trained agent (:func:`impedance_gym.policies.load`:
  a shipped name or a run/agent folder) with its own gains (variable or fixed, as trained);
  with ``fixed_K``, the same agent with its gain outputs replaced by
  constants (:class:`~impedance_gym.policies.FixedGainsWrapper`: K* from
  :func:`stiffness_vector`, the damping ratio and M* at the env's default fixed gains);
* :class:`ScriptedConfiguration` — the task's scripted policy
  (:func:`~impedance_gym.policies.scripted_policy`) in a ``gains="fixed"`` env
  with ``fixed_gains={"K": stiffness_vector(...)}`` (the env's default when None);
* :class:`OracleConfiguration` — the scripted trajectory with an oracle run's best
  fixed gains or best schedule (:mod:`impedance_gym.eval.oracle`; read by :mod:`.candidates`).

``fixed_K`` is the stiffness of the first axis (N/m, or N·m/rad in joint
space); every axis gets the env's default fixed K* scaled by the same factor,
so a Cartesian level keeps the default ratio of rotational to translational
stiffness. For an agent each axis is clipped to its ``gain_bounds`` (the
wrapper can only hold gains within them); a baseline's fixed gains are not.

Named fixed-stiffness levels (:func:`stiffness_levels`): ``medium`` is the
env's default fixed K*, ``low`` a third of it and ``high`` three times it,
each clipped to the env's ``gain_bounds["K"]``; a number is taken as K* in N/m
(or N·m/rad), applied to every axis.

Each configuration builds its own policy and env (:meth:`Configuration.build`);
its episodes run through the one rollout loop, :func:`impedance_gym.policies.rollout`
(episode i of seed s is reset with seed ``1000 * s + i``, so every configuration
meets the same episodes), in :func:`impedance_gym.eval.records.run.evaluate`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from .candidates import make_policy, oracle_run

LEVEL_FACTORS = {"low": 1.0 / 3.0, "medium": 1.0, "high": 3.0}
"""Named fixed-stiffness levels as multiples of the env's default fixed K*."""


@dataclass(frozen=True)
class Configuration:
    """One thing to evaluate: it builds its own policy and env (:meth:`build`). Use :class:`AgentConfiguration`
    or :class:`ScriptedConfiguration`.

    Attributes:
        label: its name in tables and plots.
        source: the agent's name or folder (agents), or the env id (scripted baselines).
        fixed_K: the constant stiffness (scalar, N/m) or None (the agent's own gains; the env's default fixed K*).
        level: the level name it came from (``"low"``, ``"medium"``, ``"high"``, a number as text) or "".
        env_kwargs: extra ``gym.make`` keyword arguments; for an agent they update the ones it was trained with
            (e.g. ``mass_scale`` or ``sensor`` for a robustness study).
        kind: ``"agent"`` or ``"baseline"`` (a class constant, for tables and JSON).
    """

    label: str
    source: str
    fixed_K: float | None = None
    level: str = ""
    env_kwargs: tuple[tuple[str, Any], ...] = ()
    kind: ClassVar[str] = ""

    @property
    def gains(self) -> str:
        """``"learned"`` (an agent's own variable gains), ``"fixed (trained)"`` (an agent trained with fixed
        gains, run as trained) or ``"fixed"`` (gains held here)."""
        raise NotImplementedError

    @property
    def family(self) -> str:
        """The figure group: one of :data:`FAMILIES`."""
        raise NotImplementedError

    def build(self) -> tuple[Any, gym.Env]:
        """(policy, env) of this configuration (see the module docstring); the caller closes the env."""
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """Its fields, kind, gains and family (for results.json)."""
        return dataclasses.asdict(self) | {"kind": self.kind, "gains": self.gains, "family": self.family}

    def at_stiffness(self, label: str, fixed_K: float, level: str) -> Configuration:
        """This configuration with its gains held at ``fixed_K`` (N/m), under a new label."""
        return dataclasses.replace(self, label=label, fixed_K=float(fixed_K), level=level)


@dataclass(frozen=True)
class AgentConfiguration(Configuration):
    """A trained agent (:func:`impedance_gym.policies.load`: ``source`` is a shipped name or a run/agent folder),
    with its own gains, or with its gain outputs held at ``fixed_K``
    (:class:`~impedance_gym.policies.FixedGainsWrapper`).

    Attributes:
        agent_gains: the gains mode the agent was trained in.
    """

    agent_gains: str = ""
    kind: ClassVar[str] = "agent"

    @property
    def gains(self) -> str:
        if self.fixed_K is not None:
            return "fixed"
        return "fixed (trained)" if self.agent_gains == "fixed" else "learned"

    @property
    def family(self) -> str:
        if self.fixed_K is not None:
            return "learned, gains held"
        return "fixed-gain agent" if self.agent_gains == "fixed" else "learned"

    def build(self) -> tuple[Any, gym.Env]:
        from ...policies import FixedGainsWrapper, load

        agent = load(self.source)
        env = agent.make_env(**dict(self.env_kwargs))
        if self.fixed_K is not None:
            default = env.unwrapped.layout.fixed
            variable = env.unwrapped.layout.variable_gains
            extra = {key: getattr(default, key) for key in ("damping_ratio", "M") if key in variable}
            env = FixedGainsWrapper(env, K=stiffness_vector(env, self.fixed_K, clip=True), **extra)
        return agent, env


@dataclass(frozen=True)
class ScriptedConfiguration(Configuration):
    """The task's scripted baseline (:func:`~impedance_gym.policies.scripted_policy`; ``source`` is the env id)
    in a ``gains="fixed"`` env at ``fixed_K`` (the env's default fixed K* when None)."""

    kind: ClassVar[str] = "baseline"

    @property
    def gains(self) -> str:
        return "fixed"

    @property
    def family(self) -> str:
        return "scripted"

    def build(self) -> tuple[Any, gym.Env]:
        from ...policies import scripted_policy

        kwargs = dict(self.env_kwargs)
        kwargs["gains"] = "fixed"
        if self.fixed_K is not None:
            probe = gym.make(self.source, **kwargs)  # the default fixed gains the level scales
            try:
                stiffness = stiffness_vector(probe, self.fixed_K, clip=False)
            finally:
                probe.close()
            kwargs["fixed_gains"] = {**kwargs.get("fixed_gains", {}), "K": stiffness.tolist()}
        env = gym.make(self.source, **kwargs)
        return scripted_policy(env), env


@dataclass(frozen=True)
class OracleConfiguration(Configuration):
    """One of the two configurations an oracle run judged (:func:`~.candidates.oracle_run`): the task's scripted
    trajectory, in the oracle's gains mode and env kwargs, with the run's best fixed gains (``which="best fixed"``)
    or its best schedule (``which="best schedule"``). ``source`` is the oracle run
    directory; ``env_kwargs`` update the run's own."""

    which: str = "best schedule"
    kind: ClassVar[str] = "oracle"

    @property
    def gains(self) -> str:
        return "fixed" if self.which == "best fixed" else "scheduled"

    @property
    def family(self) -> str:
        return "scripted"

    def build(self) -> tuple[Any, gym.Env]:
        results, best_fixed, best_schedule = oracle_run(self.source)
        settings = results["settings"]
        kwargs = {**settings["env_kwargs"], **dict(self.env_kwargs), "gains": settings["gains"]}
        env = gym.make(settings["env_id"], **kwargs)
        return make_policy(best_fixed if self.which == "best fixed" else best_schedule, env), env


def oracle_configurations(env_id: str, run_dir: str) -> list[OracleConfiguration]:
    """The oracle run's best fixed gains and best schedule, labelled ``oracle <its label>``.

    Raises:
        ValueError: the run was on another env; OracleError: no run there.
    """
    results, best_fixed, best_schedule = oracle_run(run_dir)
    if results["settings"]["env_id"] != env_id:
        raise ValueError(f"oracle run {str(run_dir)!r} was on {results['settings']['env_id']!r}, not {env_id!r}")
    return [
        OracleConfiguration(f"oracle {candidate.label}", str(run_dir), which=which)
        for which, candidate in (("best fixed", best_fixed), ("best schedule", best_schedule))
    ]


FAMILIES = ("learned", "learned, gains held", "fixed-gain agent", "scripted")
"""Configuration families, in figure order (:attr:`Configuration.family`)."""


def default_fixed_stiffness(env: gym.Env) -> tuple[float, float, float]:
    """(default fixed K*, lower bound, upper bound) on the first axis, N/m."""
    layout = env.unwrapped.layout
    low, high = layout.bounds.K
    return float(layout.fixed.K[0]), float(low[0]), float(high[0])


def stiffness_vector(env: gym.Env, first_axis: float, clip: bool) -> np.ndarray:
    """Per-axis K* whose first axis is ``first_axis``: the env's default fixed K* scaled by one factor, (d,).

    With ``clip``, each axis is clipped to the env's ``gain_bounds["K"]``.
    """
    layout = env.unwrapped.layout
    default = np.asarray(layout.fixed.K, dtype=float)
    values = default * (float(first_axis) / default[0])
    if clip:
        low, high = layout.bounds.K
        values = np.clip(values, low, high)
    return values


def stiffness_levels(env: gym.Env, levels: list[str]) -> dict[str, float]:
    """Level name -> K* (N/m) for ``env`` (see the module docstring); numbers pass through unclipped.

    Raises:
        ValueError: a name that is neither a level nor a number.
    """
    fixed, low, high = default_fixed_stiffness(env)
    out = {}
    for level in levels:
        if level in LEVEL_FACTORS:
            out[level] = float(np.clip(fixed * LEVEL_FACTORS[level], low, high))
        else:
            try:
                out[level] = float(level)
            except ValueError:
                raise ValueError(
                    f"fixed gain level must be one of {list(LEVEL_FACTORS)} or a number, got {level!r}"
                ) from None
    return out


def agent_label(agent: Any, source: str) -> str:
    """``<folder name> (<gains mode>)``, e.g. ``variable_kd_seed0 (variable_kd)``."""
    return f"{Path(str(source)).name} ({agent.config.gains})"


def build(config: Configuration) -> tuple[Any, gym.Env]:
    """(policy, env) of a configuration: :meth:`Configuration.build`."""
    return config.build()


def display_path(path: Path | str) -> str:
    """``path`` as a report shows it: project-relative for a shipped agent (``policies/pretrained/<name>``),
    else relative to the working directory when inside it, else its last two parts (never an absolute path)."""
    from ...policies.artifacts import pretrained_root

    path = Path(path).resolve()
    root = pretrained_root().resolve()
    if path.is_relative_to(root):
        return str(Path("policies", "pretrained", path.relative_to(root)))
    cwd = Path.cwd().resolve()
    if path.is_relative_to(cwd):
        return str(path.relative_to(cwd))
    return str(Path(*path.parts[-2:]))
