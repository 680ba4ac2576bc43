"""Learning curves against wall-clock time: evaluation return after each stretch of training.

Two configurations compared "at the same wall-clock" each train for the same budget of seconds; every
``every`` seconds of training the deterministic policy plays the same ``n_episodes`` evaluation episodes
(the same seeds each time). Evaluation time is not counted as training time, so a configuration with a
slower env is not charged for its evaluations.

``impedance-gym curves --env ID --algo ALGO --seconds S --every E --out FILE.json`` writes one curve
(:func:`write_curve`); ``--plot A.json B.json ... --png FILE`` draws several on one figure (:func:`read_curves`,
:func:`plot_curves`).
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .config import TrainConfig


def wallclock_curve(
    config: TrainConfig, seconds: float, every: float, n_episodes: int = 10, eval_seed: int = 10_000
) -> list[dict[str, float]]:
    """Train ``config`` for ``seconds`` of wall-clock; evaluate every ``every`` seconds (and at 0).

    Returns:
        one row per evaluation: ``seconds`` (training wall-clock so far), ``steps`` (env steps so far),
        ``mean_return`` and ``success`` (fraction of episodes with ``is_success``) over ``n_episodes``
        deterministic episodes seeded ``eval_seed``, ``eval_seed + 1``, ...
    """
    import numpy as np
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.utils import set_random_seed

    from ..policies.artifacts import algo_class
    from .algos import algo_kwargs
    from .envs import make_eval_env, make_training_env

    torch.set_num_threads(config.run.torch_threads)
    set_random_seed(config.seed)
    venv = make_training_env(config, None)
    eval_env = make_eval_env(config)
    rows: list[dict[str, float]] = []
    try:
        model = algo_class(config.algo)(
            env=venv, seed=config.seed, device=config.run.device, **algo_kwargs(config.hyperparams, venv.action_space)
        )
        venv.seed(config.seed)

        def evaluate(trained: float) -> None:
            normalizer = model.get_vec_normalize_env()
            if normalizer is not None:  # the training env has a VecMonitor the eval env lacks: copy, not sync
                eval_env.obs_rms = copy.deepcopy(normalizer.obs_rms)
            successes: list[bool] = []

            def collect(locals_: dict[str, Any], _globals: dict[str, Any]) -> None:
                if locals_["done"]:
                    successes.append(bool(locals_["info"].get("is_success", False)))

            eval_env.seed(eval_seed)
            returns, _ = evaluate_policy(
                model, eval_env, n_eval_episodes=n_episodes, deterministic=True, return_episode_rewards=True,
                callback=collect,
            )  # fmt: skip
            rows.append(
                {
                    "seconds": round(trained, 2),
                    "steps": int(model.num_timesteps),
                    "mean_return": float(np.mean(returns)),
                    "success": float(np.mean(successes)) if successes else 0.0,
                }
            )

        clock = {"trained": 0.0, "since": time.perf_counter(), "next": every}

        class Clock(BaseCallback):
            def _on_step(self) -> bool:
                now = time.perf_counter()
                clock["trained"] += now - clock["since"]
                if clock["trained"] >= clock["next"]:
                    evaluate(clock["trained"])
                    clock["next"] += every
                clock["since"] = time.perf_counter()  # evaluation time is not training time
                return clock["trained"] < seconds

        evaluate(0.0)
        clock["since"] = time.perf_counter()
        model.learn(total_timesteps=10**9, callback=Clock())
        if rows[-1]["steps"] < model.num_timesteps:
            evaluate(clock["trained"])
    finally:
        venv.close()
        eval_env.close()
    return rows


def plot_curves(curves: Mapping[str, Sequence[Mapping[str, float]]], path: Path, title: str) -> None:
    """Mean evaluation return against training wall-clock, one line per curve, saved as ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(7, 4))
    for label, rows in curves.items():
        axis.plot([r["seconds"] / 60 for r in rows], [r["mean_return"] for r in rows], marker="o", label=label)
    axis.set_xlabel("training wall-clock (min, evaluations excluded)")
    axis.set_ylabel("mean evaluation return")
    axis.set_title(title)
    axis.grid(alpha=0.3)
    axis.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def read_curves(paths: Sequence[Path]) -> dict[str, list[dict[str, float]]]:
    """label -> rows of each curve file :func:`write_curve` wrote."""
    curves = {}
    for path in paths:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        curves[data["label"]] = data["rows"]
    return curves


def write_curve(
    config: TrainConfig, out: Path, seconds: float, every: float, n_episodes: int = 10, label: str | None = None
) -> list[dict[str, float]]:
    """:func:`wallclock_curve` of ``config``, written to ``out`` as JSON (``label``, ``config``, ``rows`` and
    ``total_seconds``; ``label`` defaults to ``<algo> (<hyperparameter file>)``); returns the rows."""
    began = time.perf_counter()
    rows = wallclock_curve(config, seconds, every, n_episodes)
    label = label or f"{config.algo} ({Path(config.hyperparams_file).name})"
    record = {"label": label, "config": config.to_dict(), "rows": rows, "total_seconds": time.perf_counter() - began}
    Path(out).write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    return rows
