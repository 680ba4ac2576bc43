"""Callbacks of a run: periodic checkpoints that survive SIGKILL, and an evaluation that keeps the best model.

Both count environment steps (``num_timesteps``), not callback calls, so a
resumed run keeps the same schedule. Every file is written to a temporary
name and renamed into place, so a kill at any instant leaves either the old
file or the new one, never a torn one. A checkpoint exists only once its
``latest.json`` pointer names it, and the pointer is written last.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecNormalize, sync_envs_normalization

from ..policies.artifacts import SNAPSHOT_FILE, read_snapshot
from ..policies.rollout import EpisodeStats, rollout


def _replace_into(tmp: Path, path: Path) -> None:
    os.replace(tmp, path)


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as JSON atomically."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    _replace_into(tmp, path)


def save_snapshot(model: BaseAlgorithm, directory: Path, replay_buffer: bool = False, **extra: Any) -> dict[str, Any]:
    """Save the model at its ``num_timesteps``, its VecNormalize (if any) and optionally its replay buffer.

    Files are ``step_<n>_model.zip``, ``step_<n>_vecnormalize.pkl`` and
    ``step_<n>_replay_buffer.pkl`` in ``directory``, each written atomically;
    then ``snapshot.json`` is pointed at them (with ``extra`` entries).
    Returns the pointer.
    """
    directory.mkdir(parents=True, exist_ok=True)
    stem = f"step_{model.num_timesteps:012d}"
    files: dict[str, str] = {}

    def write(kind: str, name: str, save: Any) -> None:
        tmp = directory / (name + ".tmp")
        save(tmp)
        _replace_into(tmp, directory / name)
        files[kind] = name

    write("model", f"{stem}_model.zip", model.save)
    normalizer = model.get_vec_normalize_env()
    if normalizer is not None:
        write("vecnormalize", f"{stem}_vecnormalize.pkl", lambda path: normalizer.save(str(path)))
    if replay_buffer and isinstance(model, OffPolicyAlgorithm):
        write("replay_buffer", f"{stem}_replay_buffer.pkl", model.save_replay_buffer)
    pointer = {"timesteps": int(model.num_timesteps), "files": files, **extra}
    write_json(directory / SNAPSHOT_FILE, pointer)
    return pointer


def prune_snapshots(directory: Path, keep: int) -> None:
    """Delete all but the newest ``keep`` snapshots in ``directory`` (never the one ``snapshot.json`` names)."""
    pointer = read_snapshot(directory)
    current = set((pointer or {}).get("files", {}).values())
    stems = sorted({"_".join(path.name.split("_", 2)[:2]) for path in directory.glob("step_*")})
    for stem in stems[: max(0, len(stems) - keep)]:
        for path in directory.glob(f"{stem}_*"):
            if path.name not in current:
                path.unlink(missing_ok=True)


class CheckpointCallback(BaseCallback):
    """Every ``every`` steps, save a snapshot (with the replay buffer, off-policy) into ``directory``.

    Args:
        directory: the run's ``checkpoints/`` folder.
        every: steps between checkpoints (> 0).
        keep: checkpoints kept (older ones are deleted once a new one is complete).
        start: ``num_timesteps`` the run starts from (0, or the checkpoint resumed).
    """

    def __init__(self, directory: Path, every: int, keep: int = 2, start: int = 0, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.directory = Path(directory)
        self.every = every
        self.keep = keep
        self._due = (start // every + 1) * every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._due:
            self.save()
            self._due = (self.num_timesteps // self.every + 1) * self.every
        return True

    def save(self) -> dict[str, Any]:
        """Write one checkpoint at the current ``num_timesteps`` and return its pointer."""
        pointer = save_snapshot(self.model, self.directory, replay_buffer=True)
        prune_snapshots(self.directory, self.keep)
        if self.verbose:
            print(f"checkpoint at {pointer['timesteps']} steps -> {self.directory}", flush=True)
        return pointer


class EvaluationCallback(BaseCallback):
    """Every ``every`` steps, evaluate the policy on ``eval_env`` and keep the best model.

    Writes ``evaluations.npz`` (SB3 EvalCallback's format: ``timesteps``,
    ``results``, ``ep_lengths``, ``successes``) and, on a new best mean
    return, a snapshot in ``best_dir`` whose pointer also holds ``mean_reward``.
    On resume it continues the history saved up to ``start`` and the best
    return so far.

    Episodes run through the package's one rollout loop
    (:func:`impedance_gym.policies.rollout`) on the VecEnv's single env, the
    observations normalised by its frozen VecNormalize as in training. Every
    evaluation meets the same episodes: episode i is reset with seed
    ``1000 * seed + i``, so snapshots are compared on equal terms; success is
    ``info["is_success"]`` at an episode's final step.

    Args:
        eval_env: a one-env DummyVecEnv, wrapped like the training env (VecNormalize statistics are synced
            before each evaluation).
        every: steps between evaluations (> 0).
        n_episodes: episodes per evaluation.
        npz_path: the evaluations file.
        best_dir: where the best model goes.
        start: ``num_timesteps`` the run starts from.
        seed: the evaluation seed of the rollout loop's seeding rule.
    """

    def __init__(
        self,
        eval_env: VecEnv,
        every: int,
        n_episodes: int,
        npz_path: Path,
        best_dir: Path,
        start: int = 0,
        deterministic: bool = True,
        verbose: int = 1,
        seed: int = 0,
    ) -> None:
        super().__init__(verbose)
        if getattr(eval_env, "num_envs", 1) != 1 or not hasattr(eval_env.unwrapped, "envs"):
            raise ValueError("eval_env must be a DummyVecEnv of one env (optionally under VecNormalize)")
        self.eval_env = eval_env
        self.seed = seed
        self.every = every
        self.n_episodes = n_episodes
        self.npz_path = Path(npz_path)
        self.best_dir = Path(best_dir)
        self.deterministic = deterministic
        self._due = (start // every + 1) * every
        self.timesteps: list[int] = []
        self.results: list[list[float]] = []
        self.lengths: list[list[int]] = []
        self.successes: list[list[bool]] = []
        self.best_mean_reward = -math.inf
        self._restore(start)

    def _restore(self, start: int) -> None:
        if self.npz_path.is_file():
            with np.load(self.npz_path) as data:
                keep = data["timesteps"] <= start
                self.timesteps = data["timesteps"][keep].tolist()
                self.results = data["results"][keep].tolist()
                self.lengths = data["ep_lengths"][keep].tolist()
                if "successes" in data:
                    self.successes = data["successes"][keep].tolist()
        best = read_snapshot(self.best_dir)
        if best is not None:
            self.best_mean_reward = float(best["mean_reward"])

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._due:
            self.evaluate()
            self._due = (self.num_timesteps // self.every + 1) * self.every
        return True

    def evaluate(self) -> float:
        """Run one evaluation now; return its mean episode return."""
        if isinstance(self.eval_env, VecNormalize):
            sync_envs_normalization(self.training_env, self.eval_env)
        env = self.eval_env.unwrapped.envs[0]
        normalizer = self.eval_env if isinstance(self.eval_env, VecNormalize) and self.eval_env.norm_obs else None
        stats = EpisodeStats.of(rollout(_NormalizedPolicy(self.model, normalizer), env, [self.seed],
                                        self.n_episodes, self.deterministic))  # fmt: skip
        returns, lengths = stats.returns.tolist(), stats.lengths.tolist()
        successes = [bool(s) for s in stats.successes]
        self.timesteps.append(self.num_timesteps)
        self.results.append([float(r) for r in returns])
        self.lengths.append([int(n) for n in lengths])
        arrays: dict[str, Any] = {"timesteps": self.timesteps, "results": self.results, "ep_lengths": self.lengths}
        if len(successes) == self.n_episodes:
            self.successes.append(successes)
            if len(self.successes) == len(self.timesteps):
                arrays["successes"] = self.successes
        tmp = self.npz_path.with_name(self.npz_path.name + ".tmp")
        self.npz_path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as handle:
            np.savez(handle, **arrays)
        _replace_into(tmp, self.npz_path)

        mean = float(np.mean(returns))
        self.logger.record("eval/mean_reward", mean)
        self.logger.record("eval/mean_ep_length", float(np.mean(lengths)))
        if successes:
            self.logger.record("eval/success_rate", float(np.mean(successes)))
        new_best = mean > self.best_mean_reward
        if new_best:
            self.best_mean_reward = mean
            save_snapshot(self.model, self.best_dir, mean_reward=mean)
            prune_snapshots(self.best_dir, keep=1)
        if self.verbose:
            rate = f", success {np.mean(successes):.0%}" if successes else ""
            print(
                f"eval at {self.num_timesteps} steps: return {mean:.2f} +/- {np.std(returns):.2f}{rate}"
                + (" (new best)" if new_best else ""),
                flush=True,
            )
        return mean


class _NormalizedPolicy:
    """``model.predict`` on observations normalised by a frozen VecNormalize (None: as they come)."""

    def __init__(self, model: BaseAlgorithm, normalizer: VecNormalize | None) -> None:
        self.model, self.normalizer = model, normalizer

    def predict(self, obs: Any, deterministic: bool = True) -> tuple[Any, Any]:
        if self.normalizer is not None:
            obs = self.normalizer.normalize_obs(obs)
        return self.model.predict(obs, deterministic=deterministic)
