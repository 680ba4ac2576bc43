"""One training run: vectorised envs, VecNormalize, TensorBoard, evaluation, checkpoints, resume.

A run directory holds::

    config.yaml          the full TrainConfig (env id and kwargs, algo, hyperparameters, run settings)
    command.txt          the command of every invocation, one a line (the first made the run)
    provenance.json      per invocation: git commit, package versions, python, platform, time
    checkpoints/         snapshots every run.checkpoint_freq steps (model, VecNormalize, replay buffer)
    best/                the best model by evaluation return (and its VecNormalize)
    final/               the model at the end of training
    eval/evaluations.npz the evaluation history (SB3 EvalCallback's format)
    monitor/             per-env episode logs (return, length, is_success)
    tb/                  TensorBoard logs

Each snapshot folder has a ``snapshot.json`` naming its files, written last
(:mod:`impedance_gym.train.callbacks`), so a run killed with SIGKILL resumes
from its last complete checkpoint and loses at most ``checkpoint_freq`` steps.
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import shutil
import sys
import time
from pathlib import Path
from typing import Any, NamedTuple

from ..policies.artifacts import algo_class, read_snapshot
from .algos import algo_kwargs
from .callbacks import (
    CheckpointCallback,
    EvaluationCallback,
    prune_snapshots,
    save_snapshot,
    write_json,
)
from .config import TrainConfig, check_threads, read_config, resolve_hyperparams_file, write_yaml
from .envs import make_eval_env, make_training_env
from .exceptions import (
    ConfigMismatchError,
    InvalidHyperparamsError,
    MissingCheckpointError,
    RunExistsError,
)
from .provenance import provenance

EVAL_SEED_OFFSET = 1000
"""The evaluation callback's seed is the run's seed plus this: its episodes (reset seeds 1000 * (1000 + seed) + i,
the rollout loop's rule) never meet the training envs' (seeded from the run's seed upwards)."""


@dataclasses.dataclass(frozen=True)
class RunLayout:
    """Paths inside a run directory (see the module docstring)."""

    root: Path

    @property
    def config(self) -> Path:
        return self.root / "config.yaml"

    @property
    def command(self) -> Path:
        return self.root / "command.txt"

    @property
    def provenance(self) -> Path:
        return self.root / "provenance.json"

    @property
    def checkpoints(self) -> Path:
        return self.root / "checkpoints"

    @property
    def best(self) -> Path:
        return self.root / "best"

    @property
    def final(self) -> Path:
        return self.root / "final"

    @property
    def evaluations(self) -> Path:
        return self.root / "eval" / "evaluations.npz"

    @property
    def monitor(self) -> Path:
        return self.root / "monitor"

    @property
    def tensorboard(self) -> Path:
        return self.root / "tb"


class RunResult(NamedTuple):
    """What :func:`train` did.

    Attributes:
        out: the run directory.
        timesteps: ``num_timesteps`` at the end (PPO rounds up to whole rollouts).
        resumed_from: the checkpoint's timesteps, or None for a fresh run.
        seconds: wall time of learning, s.
        steps_per_second: environment steps per second of wall time during learning.
    """

    out: Path
    timesteps: int
    resumed_from: int | None
    seconds: float
    steps_per_second: float


def default_command() -> str:
    """The current process's command line, shell-quoted."""
    return shlex.join(getattr(sys, "orig_argv", sys.argv))


def _record_invocation(layout: RunLayout, command: str) -> None:
    with open(layout.command, "a", encoding="utf-8") as handle:
        handle.write(command + "\n")
    records = json.loads(layout.provenance.read_text(encoding="utf-8")) if layout.provenance.is_file() else []
    records.append(provenance(command))
    write_json(layout.provenance, records)


def resume_config(out: Path, steps: int | None = None, **given: Any) -> TrainConfig:
    """The saved configuration of the run in ``out``, for ``--resume``.

    Args:
        out: the run directory.
        steps: a new total (to train further); None keeps the saved one.
        given: options passed again (``env_id``, ``algo``, ``gains``, ``seed``, ``n_envs``); None values are
            ignored, others must equal the saved ones.

    Raises:
        MissingCheckpointError: no ``config.yaml`` in ``out``.
        ConfigMismatchError: a given option differs from the saved configuration.
    """
    layout = RunLayout(Path(out))
    if not layout.config.is_file():
        raise MissingCheckpointError("cannot resume: no run configuration", layout.config)
    config = read_config(layout.config)
    for key, value in given.items():
        if value is not None and getattr(config, key) != value:
            raise ConfigMismatchError(
                f"--resume: {key}={value!r} differs from the run's {key}={getattr(config, key)!r} ({layout.config})"
            )
    if steps is not None:
        config = config.replace(steps=steps, hyperparams={**config.hyperparams, "n_timesteps": steps})
    return config


def train(
    config: TrainConfig,
    out: Path | str,
    *,
    resume: bool = False,
    command: str | None = None,
    progress_bar: bool = False,
    verbose: int = 1,
) -> RunResult:
    """Train ``config`` into the run directory ``out`` (or continue its last checkpoint with ``resume``).

    Args:
        config: the run (:func:`~impedance_gym.train.config.resolve_config`, or
            :func:`resume_config` when resuming).
        out: the run directory; created if missing.
        resume: continue from the last checkpoint in ``out/checkpoints``.
        command: recorded in ``command.txt`` (default: this process's command line).
        progress_bar: show SB3's progress bar (tqdm + rich).
        verbose: 0 silent; 1 evaluations and checkpoints; 2 also SB3's training tables.

    Raises:
        RunExistsError: ``out`` already holds a run and ``resume`` is False.
        ThreadSettingsError: ``config.run.torch_threads`` exceeds the CPUs this process may use.
        MissingCheckpointError: ``resume`` and there is no checkpoint.
        InvalidHyperparamsError: the algorithm rejects a hyperparameter.
    """
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.utils import set_random_seed

    check_threads(config.run)  # before anything is built (a saved config may come from a bigger machine)
    layout = RunLayout(Path(out))
    pointer = None
    if resume:
        pointer = read_snapshot(layout.checkpoints)
        if pointer is None:
            raise MissingCheckpointError("cannot resume: no checkpoint", layout.checkpoints / "snapshot.json")
    elif layout.config.exists():
        raise RunExistsError(layout.root)
    start = 0 if pointer is None else int(pointer["timesteps"])
    created = not layout.root.exists()
    layout.root.mkdir(parents=True, exist_ok=True)

    torch.set_num_threads(config.run.torch_threads)
    seed = config.seed + start  # a resumed run draws fresh episodes, not the first ones again
    set_random_seed(seed)
    files = {} if pointer is None else pointer["files"]
    stats = layout.checkpoints / files["vecnormalize"] if "vecnormalize" in files else None
    venv = eval_env = None
    try:
        venv = make_training_env(config, layout.monitor, normalize_stats=stats)
        eval_env = make_eval_env(config) if config.run.eval_freq > 0 else None
        model = _build_model(config, venv, layout, pointer, verbose)
    except BaseException:
        for env in (venv, eval_env):
            if env is not None:
                env.close()
        if created:  # a run that never started leaves nothing behind
            shutil.rmtree(layout.root, ignore_errors=True)
        raise
    write_yaml(layout.config, config.to_dict())
    _record_invocation(layout, command or default_command())
    try:
        venv.seed(seed)
        if eval_env is not None:
            eval_env.seed(seed + 1_000_003)
        callbacks = []
        if config.run.checkpoint_freq > 0:
            callbacks.append(
                CheckpointCallback(
                    layout.checkpoints, config.run.checkpoint_freq, config.run.keep_checkpoints, start, verbose
                )
            )
        if eval_env is not None:
            callbacks.append(
                EvaluationCallback(
                    eval_env,
                    config.run.eval_freq,
                    config.run.n_eval_episodes,
                    layout.evaluations,
                    layout.best,
                    start,
                    verbose=verbose,
                    seed=EVAL_SEED_OFFSET + config.seed,
                )
            )
        remaining = config.steps - start
        began = time.perf_counter()
        if remaining > 0:
            if verbose:
                where = f"resuming from {start} steps" if resume else "starting"
                print(
                    f"{config.algo} on {config.env_id} ({config.gains}), {config.n_envs} envs: {where}, "
                    f"{config.steps} steps in total -> {layout.root}",
                    flush=True,
                )
            try:
                model.learn(
                    total_timesteps=remaining,
                    callback=CallbackList(callbacks),
                    reset_num_timesteps=not resume,
                    tb_log_name=config.algo.upper(),
                    progress_bar=progress_bar,
                )
            except KeyboardInterrupt:
                save_snapshot(model, layout.checkpoints, replay_buffer=True)
                raise
        elif verbose:
            print(f"{layout.root}: already trained to {start} >= {config.steps} steps", flush=True)
        seconds = time.perf_counter() - began
        if model.num_timesteps > start or not (layout.final / "snapshot.json").is_file():
            save_snapshot(model, layout.final)
            prune_snapshots(layout.final, keep=1)
            if config.run.checkpoint_freq > 0:
                save_snapshot(model, layout.checkpoints, replay_buffer=True)
                prune_snapshots(layout.checkpoints, config.run.keep_checkpoints)
    finally:
        venv.close()
        if eval_env is not None:
            eval_env.close()
    done = int(model.num_timesteps) - start
    return RunResult(
        layout.root,
        int(model.num_timesteps),
        None if pointer is None else start,
        seconds,
        done / seconds if seconds > 0 else 0.0,
    )


def _build_model(config: TrainConfig, venv: Any, layout: RunLayout, pointer: dict[str, Any] | None, verbose: int):
    cls = algo_class(config.algo)
    common = {"device": config.run.device, "tensorboard_log": str(layout.tensorboard), "verbose": max(0, verbose - 1)}
    if pointer is not None:
        files = pointer["files"]
        model = cls.load(layout.checkpoints / files["model"], env=venv, **common)
        if "replay_buffer" in files:
            model.load_replay_buffer(layout.checkpoints / files["replay_buffer"])
        return model
    kwargs = algo_kwargs(config.hyperparams, venv.action_space)
    if config.run.demo_episodes:
        from .demonstrations import DemoReplayBuffer

        kwargs["replay_buffer_class"] = DemoReplayBuffer
        # SB3 ignores its n_steps with a custom buffer class; the buffer computes the n-step returns itself
        n_step = {"n_steps": kwargs.pop("n_steps"), "gamma": kwargs.get("gamma", 0.99)} if "n_steps" in kwargs else {}
        kwargs["replay_buffer_kwargs"] = {
            **kwargs.get("replay_buffer_kwargs", {}), "demo_ratio": config.run.demo_ratio, **n_step
        }  # fmt: skip
    try:
        model = cls(env=venv, seed=config.seed, **common, **kwargs)
    except TypeError as error:
        source = resolve_hyperparams_file(config.hyperparams_file)
        raise InvalidHyperparamsError(
            f"{config.algo} rejects a hyperparameter (from {source} or its overrides): {error}"
        ) from error
    if config.run.demo_episodes:
        _seed_demonstrations(config, model)
    return model


DEMO_SEED = 70
"""Demonstration episode i is reset with ``episode_seed(DEMO_SEED, i)``: every agent of a task, of either side and
any training seed, gets the same demonstrations, on seeds disjoint from the oracle's (0-2) and the evaluations'."""


def _seed_demonstrations(config: TrainConfig, model: Any) -> None:
    """Put ``config.run.demo_episodes`` demonstration episodes in ``model``'s replay buffer (a fresh run; a resumed
    run loads its buffer, demonstrations included)."""
    from ..policies.rollout import episode_seed
    from .demonstrations import collect_demonstrations
    from .envs import env_factory

    env = env_factory(config, None)()
    try:
        seeds = [episode_seed(DEMO_SEED, i) for i in range(config.run.demo_episodes)]
        model.replay_buffer.add_demonstrations(collect_demonstrations(env, config.run.demo_episodes, seeds))
    finally:
        env.close()
