"""Turning a finished run into a shipped agent: ``policies/pretrained/<name>/``.

An exported agent folder holds::

    model.zip           the policy (the run's best snapshot by default), without its optimisers' moments
                        (for acting, not for resuming: a third to half the size); for sbx, the networks'
                        arrays and policy_kwargs only (policies.sbx_artifact: no pickle, no paths)
    vecnormalize.pkl    its observation normalisation (only if the run normalised)
    config.yaml         the run's full configuration
    command.txt         the command(s) that made it
    provenance.json     git commit and package versions of each invocation
    learning_curve.png  evaluation return (and training episodes) against environment steps
    agent.json          which snapshot was exported: timesteps, evaluation return, env, algo, gains

:func:`impedance_gym.policies.load` reads it back.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..policies.artifacts import SBX_ALGOS, algo_class, pretrained_root, read_snapshot
from ..policies.sbx_artifact import save_sbx_policy
from .config import read_config
from .exceptions import MissingCheckpointError, TrainingError
from .run import RunLayout

AGENT_MODEL = "model.zip"
AGENT_NORMALIZE = "vecnormalize.pkl"
AGENT_META = "agent.json"
CURVE_FILE = "learning_curve.png"
SNAPSHOTS = ("best", "final")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def _monitor_curve(monitor_dir: Path) -> tuple[np.ndarray, np.ndarray] | None:
    files = sorted(monitor_dir.glob("*.monitor.csv"))
    steps, returns = [], []
    for path in files:
        rows = np.genfromtxt(path, delimiter=",", skip_header=2, usecols=(0, 1), ndmin=2)
        if rows.size == 0:
            continue
        steps.append(np.cumsum(rows[:, 1]) * len(files))  # env steps of all envs, assuming they advance together
        returns.append(rows[:, 0])
    if not steps:
        return None
    order = np.argsort(np.concatenate(steps), kind="stable")
    return np.concatenate(steps)[order], np.concatenate(returns)[order]


def plot_learning_curve(run_dir: Path | str, png: Path | str, window: int = 20) -> Path:
    """Write the learning curve of a run: evaluation mean ± std, and a rolling mean of training episodes.

    Args:
        run_dir: the run directory.
        png: output file.
        window: episodes in the rolling mean of the training returns.

    Raises:
        MissingCheckpointError: the run has neither ``eval/evaluations.npz`` nor monitor files.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    layout = RunLayout(Path(run_dir))
    training = _monitor_curve(layout.monitor) if layout.monitor.is_dir() else None
    if not layout.evaluations.is_file() and training is None:
        raise MissingCheckpointError("no learning-curve data (evaluations or monitor logs)", layout.evaluations)
    config = read_config(layout.config) if layout.config.is_file() else None
    figure, axes = plt.subplots(figsize=(6.4, 4.0), dpi=100)
    if training is not None:
        steps, returns = training
        kernel = np.ones(min(window, len(returns))) / min(window, len(returns))
        smooth = np.convolve(returns, kernel, mode="valid")
        axes.plot(
            steps[len(steps) - len(smooth) :],
            smooth,
            color="0.6",
            lw=1,
            label=f"training episodes (mean of {len(kernel)})",
        )
    if layout.evaluations.is_file():
        with np.load(layout.evaluations) as data:
            timesteps, results = data["timesteps"], np.asarray(data["results"], dtype=float)
        mean, std = results.mean(axis=1), results.std(axis=1)
        axes.plot(timesteps, mean, color="C0", marker="o", ms=3, label="evaluation (deterministic)")
        axes.fill_between(timesteps, mean - std, mean + std, color="C0", alpha=0.2)
    axes.set_xlabel("environment steps")
    axes.set_ylabel("episode return")
    if config is not None:
        axes.set_title(f"{config.algo.upper()} on {config.env_id} ({config.gains}), seed {config.seed}")
    axes.grid(alpha=0.3)
    axes.legend(loc="lower right")
    figure.tight_layout()
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(png)
    plt.close(figure)
    return png


def save_for_acting(algo: str, source: Path, dest: Path) -> None:
    """Save the model in ``source`` as ``dest`` with its optimisers' per-parameter state (Adam's moments) cleared.

    Predictions are unchanged (the parameters are the same); SB3's ``load`` still finds every optimiser. An sbx
    algorithm is written instead as plain arrays (:func:`~impedance_gym.policies.sbx_artifact.save_sbx_policy`):
    SB3's zip of it pickles code objects by their absolute venv paths and loads nowhere else.
    """
    if algo in SBX_ALGOS:
        save_sbx_policy(algo_class(algo).load(source), algo, dest)
        return
    model = algo_class(algo).load(source, device="cpu")
    for name in model._get_torch_save_params()[0]:
        holder = model
        for part in name.split("."):
            holder = getattr(holder, part)
        if isinstance(holder, torch.optim.Optimizer):
            holder.state.clear()
    model.save(dest)


def export_run(
    run_dir: Path | str, name: str, dest_root: Path | str | None = None, snapshot: str = "best", overwrite: bool = False
) -> Path:
    """Copy a run's agent, configuration, command and provenance into ``<dest_root>/<name>/``, with its curve.

    Args:
        run_dir: the run directory.
        name: the agent's name (letters, digits, ``_.-``); :func:`impedance_gym.policies.pretrained` lists it.
        dest_root: default the package's ``policies/pretrained/``.
        snapshot: ``"best"`` (by evaluation) or ``"final"``.
        overwrite: replace an existing agent of that name.

    ``agent.json`` records the snapshot's training-evaluation ``mean_reward`` and the step it was measured at
    (``mean_reward_at``); a final snapshot, which has no evaluation of its own, takes the run's last one.

    Raises:
        TrainingError: bad name or snapshot kind.
        MissingCheckpointError: no ``config.yaml`` or no such snapshot in the run.
        FileExistsError: the agent exists and ``overwrite`` is False.
    """
    if not _NAME.match(name):
        raise TrainingError(f"agent name must be letters, digits and _.- (not starting with them), got {name!r}")
    if snapshot not in SNAPSHOTS:
        raise TrainingError(f"snapshot must be one of {list(SNAPSHOTS)}, got {snapshot!r}")
    layout = RunLayout(Path(run_dir))
    if not layout.config.is_file():
        raise MissingCheckpointError("not a run directory (no config.yaml)", layout.config)
    source = getattr(layout, snapshot)
    pointer = read_snapshot(source)
    if pointer is None:
        raise MissingCheckpointError(f"the run has no {snapshot} snapshot", source / "snapshot.json")
    dest = Path(dest_root) if dest_root is not None else pretrained_root()
    dest = dest / name
    if dest.exists():
        if not overwrite:
            raise FileExistsError(f"{dest} exists; pass overwrite=True (--overwrite) to replace it")
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    config = read_config(layout.config)
    save_for_acting(config.algo, source / pointer["files"]["model"], dest / AGENT_MODEL)
    if "vecnormalize" in pointer["files"]:
        shutil.copyfile(source / pointer["files"]["vecnormalize"], dest / AGENT_NORMALIZE)
    for path in (layout.config, layout.command, layout.provenance):
        if path.is_file():
            shutil.copyfile(path, dest / path.name)
    mean_reward, evaluated_at = pointer.get("mean_reward"), pointer["timesteps"]
    if mean_reward is None and layout.evaluations.is_file():  # a final snapshot: the run's last evaluation
        import numpy as np

        with np.load(layout.evaluations) as evaluations:
            if len(evaluations["timesteps"]):
                mean_reward = float(evaluations["results"][-1].mean())
                evaluated_at = int(evaluations["timesteps"][-1])
    meta: dict[str, Any] = {
        "name": name,
        "snapshot": snapshot,
        "timesteps": pointer["timesteps"],
        "mean_reward": mean_reward,
        "mean_reward_at": evaluated_at,
        "env_id": config.env_id,
        "algo": config.algo,
        "gains": config.gains,
        "seed": config.seed,
    }
    (dest / AGENT_META).write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    try:
        plot_learning_curve(layout.root, dest / CURVE_FILE)
    except MissingCheckpointError:
        pass  # a run without evaluations or monitor logs ships without a curve
    return dest
