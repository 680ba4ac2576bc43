"""Does the off-policy learner keep up with the env? (``impedance-gym bench --learner``, issue 24).

An off-policy learner at update-to-data ratio (UTD) 1 does one gradient update per env step. On 2 cores it
keeps up only if its updates per second reach the env's steps per second. For each arm task this measures,
in one run:

* the env's steps per second (``gym.make`` in the learner's gains mode, seeded random actions, resets
  included), per CPU-second of this process;
* each candidate learner's gradient updates per second on a replay buffer of that task's observation and
  action shapes (filled with samples of its spaces: an update's cost does not depend on the data), per
  CPU-second, after a warm-up call (JAX compiles its fused update there);
* their ratio: the UTD at which the learner would keep up (``>= 1`` meets issue 24's target).

Candidates are :class:`LearnerCandidate` rows; libraries that are not installed are reported as missing, not
skipped silently. sbx (SB3's API in JAX) is a dependency since issue 24, and its ``sbx_sac.yml`` default
(64x64, LayerNorm critic, 32 fused updates) is the row marked "(the sbx_sac.yml default)". JAX is loaded with
XLA on one thread (:data:`~impedance_gym.policies.artifacts.XLA_ONE_THREAD`), as training loads it.
"""

from __future__ import annotations

import dataclasses
import importlib
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..control.exceptions import ImpedanceGymError


class LearnerBenchError(ImpedanceGymError, ValueError):
    """Bad ``bench --learner`` input (the message says which)."""


@dataclasses.dataclass(frozen=True)
class LearnerCandidate:
    """One learner configuration.

    Attributes:
        name: the row's label.
        module, algo: the class, e.g. ``("stable_baselines3", "SAC")``, ``("sbx", "CrossQ")``.
        net_arch: hidden layers of the actor and the critics.
        gradient_steps: updates per ``train`` call (sbx fuses them into one compiled loop).
        batch_size: transitions per update.
        layer_norm: LayerNorm in the critics (sbx's ``layer_norm`` policy keyword; RLPD's critic).
    """

    name: str
    module: str
    algo: str
    net_arch: tuple[int, ...]
    gradient_steps: int
    batch_size: int = 256
    layer_norm: bool = False


CANDIDATES: tuple[LearnerCandidate, ...] = (
    LearnerCandidate("SB3 SAC 256x256, 1 update per call", "stable_baselines3", "SAC", (256, 256), 1),
    LearnerCandidate("SB3 SAC 64x64, 32 per call", "stable_baselines3", "SAC", (64, 64), 32),
    LearnerCandidate("sb3-contrib CrossQ 256x256, 32 per call", "sb3_contrib", "CrossQ", (256, 256), 32),
    LearnerCandidate("sbx SAC 256x256, 32 fused", "sbx", "SAC", (256, 256), 32),
    LearnerCandidate("sbx SAC 64x64, 32 fused", "sbx", "SAC", (64, 64), 32),
    LearnerCandidate(
        "sbx SAC 64x64 LayerNorm, 32 fused (the sbx_sac.yml default)", "sbx", "SAC", (64, 64), 32, layer_norm=True
    ),
    LearnerCandidate("sbx CrossQ 256x256, 32 fused", "sbx", "CrossQ", (256, 256), 32),
    LearnerCandidate("sbx CrossQ 64x64, 32 fused", "sbx", "CrossQ", (64, 64), 32),
)
"""The candidates ``bench --learner`` measures by default: issue 24's table, on the real tasks' shapes."""


@dataclasses.dataclass(frozen=True)
class LearnerRow:
    """One (task, learner) measurement; ``updates_per_second`` is None when the library is missing."""

    env_id: str
    learner: str
    env_steps_per_second: float
    updates_per_second: float | None

    @property
    def keeps_up_at_utd(self) -> float | None:
        """Updates per env step the learner sustains: ``>= 1`` keeps up at UTD 1."""
        if self.updates_per_second is None:
            return None
        return self.updates_per_second / self.env_steps_per_second


def step_randomly(env: Any, rng: np.random.Generator, steps: int) -> None:
    """``steps`` steps of ``env`` under uniform actions from ``rng`` within its bounds, resetting at episode ends."""
    low, high = env.action_space.low, env.action_space.high
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(rng.uniform(low, high))
        if terminated or truncated:
            env.reset()


def env_rate(env_id: str, gains: str = "variable_kd", steps: int = 300, seed: int = 0) -> float:
    """Env steps per CPU-second of ``gym.make(env_id, gains=gains)`` under seeded uniform actions (after 20
    untimed steps)."""
    import gymnasium as gym

    env = gym.make(env_id, gains=gains)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    step_randomly(env, rng, 20)
    start = time.process_time()
    step_randomly(env, rng, steps)
    elapsed = time.process_time() - start
    env.close()
    return steps / elapsed


def _learner_class(candidate: LearnerCandidate) -> type | None:
    if candidate.module == "sbx":  # JAX on one thread, as training loads it
        from ..policies.artifacts import one_xla_thread

        one_xla_thread()
    try:
        return getattr(importlib.import_module(candidate.module), candidate.algo)
    except ImportError:
        return None


WARMUP_CALLS = 4
"""Untimed ``train`` calls before timing: sbx's CrossQ compiles three variants of its fused update (its actor
is updated every third step), each on the first call that needs it (about 10 CPU-s each on this machine)."""


def update_rate(
    candidate: LearnerCandidate, observation_space: Any, action_space: Any, calls: int = 5, seed: int = 0
) -> float | None:
    """Gradient updates per CPU-second of ``candidate`` on these spaces (None if its library is missing).

    The buffer holds ``4 * batch_size`` transitions sampled from the spaces; :data:`WARMUP_CALLS` untimed
    ``train`` calls warm up (and compile), then ``calls`` calls of ``gradient_steps`` updates each are timed.
    """
    import gymnasium as gym

    cls = _learner_class(candidate)
    if cls is None:
        return None

    class _Shapes(gym.Env):
        """An env of the task's spaces; the learner never steps it."""

        def __init__(self) -> None:
            self.observation_space, self.action_space = observation_space, action_space

        def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[np.ndarray, dict]:
            return self.observation_space.sample(), {}

        def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
            return self.observation_space.sample(), 0.0, False, False, {}

    model = cls(
        "MlpPolicy",
        _Shapes(),
        batch_size=candidate.batch_size,
        gradient_steps=candidate.gradient_steps,
        learning_starts=0,
        policy_kwargs={"net_arch": list(candidate.net_arch), **({"layer_norm": True} if candidate.layer_norm else {})},
        seed=seed,
        verbose=0,
    )
    from stable_baselines3.common.logger import Logger

    model.set_logger(Logger(folder=None, output_formats=[]))  # train() records to a logger; learn() is not run
    observation_space.seed(seed)
    action_space.seed(seed)
    for _ in range(4 * candidate.batch_size):
        obs, next_obs = observation_space.sample()[None], observation_space.sample()[None]
        model.replay_buffer.add(obs, next_obs, action_space.sample()[None], np.zeros(1), np.zeros(1), [{}])
    for _ in range(WARMUP_CALLS):
        model.train(gradient_steps=candidate.gradient_steps, batch_size=candidate.batch_size)
    start = time.process_time()
    for _ in range(calls):
        model.train(gradient_steps=candidate.gradient_steps, batch_size=candidate.batch_size)
    elapsed = time.process_time() - start
    return calls * candidate.gradient_steps / elapsed


def learner_bench(
    env_ids: Sequence[str],
    candidates: Sequence[LearnerCandidate] = CANDIDATES,
    gains: str = "variable_kd",
    env_steps: int = 300,
    calls: int = 5,
) -> list[LearnerRow]:
    """One :class:`LearnerRow` per (task, candidate): the env's rate and each learner's, in this process.

    Raises:
        LearnerBenchError: no task, or no candidate.
    """
    import gymnasium as gym
    import torch

    if not env_ids:
        raise LearnerBenchError("bench --learner needs at least one env id")
    if not candidates:
        raise LearnerBenchError("bench --learner needs at least one learner candidate")
    torch.set_num_threads(1)  # as training runs: one thread each for the learner and an env process
    rows = []
    for env_id in env_ids:
        env = gym.make(env_id, gains=gains)
        spaces = env.observation_space, env.action_space
        env.close()
        steps_per_second = env_rate(env_id, gains, env_steps)
        for candidate in candidates:
            rows.append(LearnerRow(env_id, candidate.name, steps_per_second, update_rate(candidate, *spaces, calls)))
    return rows


def format_learner_table(rows: Sequence[LearnerRow]) -> str:
    """The Markdown table ``bench --learner`` prints."""
    lines = [
        "| env | learner | env steps/s | updates/s | keeps up at UTD | meets UTD >= 1 |",
        "|---|---|---:|---:|---:|---|",
    ]
    for row in rows:
        if row.updates_per_second is None:
            lines.append(f"| {row.env_id} | {row.learner} | {row.env_steps_per_second:.0f} | not installed | — | — |")
            continue
        utd = row.keeps_up_at_utd
        lines.append(
            f"| {row.env_id} | {row.learner} | {row.env_steps_per_second:.0f} | {row.updates_per_second:.0f} "
            f"| {utd:.2f} | {'yes' if utd >= 1.0 else 'no'} |"
        )
    return "\n".join(lines)


def arm_tasks() -> tuple[str, ...]:
    """The robosuite contact tasks (a card with an oracle): the default ids of ``bench --learner``."""
    from ..envs import task_cards

    return tuple(card.id for card in task_cards() if card.backend == "robosuite" and card.oracle is not None)


def run_learner_bench(ids: Sequence[str] | None = None, env_steps: int = 300, calls: int = 5) -> str:
    """Measure, print and return the ``bench --learner`` table (with the load average, as every bench does)."""
    import os

    table = format_learner_table(learner_bench(ids or arm_tasks(), env_steps=env_steps, calls=calls))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"Learner throughput against the env's: gradient updates per CPU-second of each candidate (batch 256, after "
        f"{WARMUP_CALLS} warm-up calls, {calls} timed) beside the env's steps per CPU-second ({env_steps} "
        f"random-action steps, variable_kd), one torch thread. Load average at the end: {load:.2f}.\n{table}",
        flush=True,
    )
    return table
