"""Agents and baselines: shipped trained agents, scripted fixed-gain baselines, fixed-gain ablations.

* :func:`load` and :func:`pretrained`: trained agents (shipped, or any run directory).
* :func:`scripted_policy`: the scripted virtual-trajectory baseline of a task.
* :class:`FixedGainsWrapper` / :class:`FixedGainsPolicy`: an agent's gain outputs replaced by constants.
* :class:`ResidualWrapper`: an agent that corrects a scripted baseline's trajectory and sets the gains.
* :func:`rollout` / :func:`run_episode`: the one rollout loop, one :class:`EpisodeRecord` per episode (seeding rule
  :func:`episode_seed`); :func:`run_episodes`: returns, lengths and successes from it.
* :class:`ScheduledPolicy`: a scripted baseline's trajectory with the gains of a :class:`PhaseSchedule`
  (:func:`hand_schedule`: each contact task's hand-written one; the oracle's schedule family).
* :func:`run_episodes`: returns, lengths and successes of a policy on one env.
"""

from .agent import Agent, AgentNotFoundError, load, pretrained
from .artifacts import AgentSpec, MissingCheckpointError
from .fixed_gains import FixedGainsPolicy, FixedGainsWrapper, gain_overrides
from .residual import ResidualWrapper
from .rollout import EpisodeRecord, EpisodeStats, episode_seed, rollout, run_episode, run_episodes
from .sbx_artifact import InvalidAgentFileError
from .schedules import PhaseGains, PhaseSchedule, ScheduledPolicy, ScheduleParams, hand_schedule
from .scripted import (
    NoScriptedPolicyError,
    ScriptedPolicy,
    scripted_policy,
)

__all__ = [
    "Agent",
    "AgentNotFoundError",
    "AgentSpec",
    "EpisodeRecord",
    "EpisodeStats",
    "FixedGainsPolicy",
    "FixedGainsWrapper",
    "InvalidAgentFileError",
    "MissingCheckpointError",
    "NoScriptedPolicyError",
    "PhaseGains",
    "PhaseSchedule",
    "ResidualWrapper",
    "ScheduleParams",
    "ScheduledPolicy",
    "ScriptedPolicy",
    "episode_seed",
    "gain_overrides",
    "hand_schedule",
    "load",
    "pretrained",
    "rollout",
    "run_episode",
    "run_episodes",
    "scripted_policy",
]
