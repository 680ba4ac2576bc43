"""The run stage of an evaluation: every configuration's episodes, in one or more processes, with progress.

:func:`evaluate` splits each configuration's episodes into chunks of
consecutive episodes of one seed and hands them to ``workers`` processes
(forked, so they share the parent's imports; each builds a configuration's
policy and env once, :meth:`~impedance_gym.eval.configs.configuration.Configuration.build`,
and keeps it for later chunks). Every chunk runs through the one rollout
loop, :func:`impedance_gym.policies.rollout`, so episode i of seed s is reset
with seed ``1000 * s + i`` wherever it runs: the records do not depend on
``workers`` (tests/test_eval_cli.py checks it). With ``workers=1`` everything
runs in this process, and so it does once JAX has started here (an sbx agent
loaded): a fork of a process whose JAX threads run deadlocks (JAX warns so,
and the workers of ``eval --workers 2`` with two sbx agents hung at 0 % CPU).

Progress: a tqdm bar per configuration, advanced per episode (shown when
stderr is a terminal), and ``on_done(label, records)`` called once per
finished configuration, in configuration order as they finish.
"""

from __future__ import annotations

import multiprocessing
import queue
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

import numpy as np
import pandas as pd

from ...policies.rollout import EpisodeRecord, rollout
from ..configs.configuration import Configuration
from ..stats.metrics import episode_metrics

Chunk = tuple[int, int, int, int]
"""(configuration index, seed, first episode, end episode)."""

_WORKER: dict[str, Any] = {}
"""Per-process state of a rollout worker: the configurations, the progress queue and the built (policy, env)s."""


def chunks(n_configs: int, seeds: Sequence[int], episodes: int, workers: int) -> list[Chunk]:
    """Configuration-major chunks of consecutive episodes of one seed: about 4 chunks per worker and
    configuration (so the workers stay busy until the last configuration), at least 1 episode each."""
    per_seed = max(1, -(-episodes * len(seeds) // (4 * workers)) if workers > 1 else episodes)
    out = []
    for index in range(n_configs):
        for seed in seeds:
            for start in range(0, episodes, per_seed):
                out.append((index, int(seed), start, min(episodes, start + per_seed)))
    return out


def _init_worker(configs: Sequence[Configuration], progress: Any) -> None:
    try:
        import torch

        torch.set_num_threads(1)  # one policy evaluation at a time: torch's thread pool only contends with the envs
    except ImportError:  # pragma: no cover - torch is a dependency
        pass
    _WORKER.update(configs=list(configs), progress=progress, built={})


def _run_chunk(chunk: Chunk) -> tuple[Chunk, list[EpisodeRecord]]:
    index, seed, start, end = chunk
    built = _WORKER["built"]
    if index not in built:
        built[index] = _WORKER["configs"][index].build()
    policy, env = built[index]
    progress = _WORKER["progress"]

    def tick(_record: EpisodeRecord) -> None:
        if progress is not None:
            progress.put(index)

    return chunk, rollout(policy, env, [seed], end, on_episode=tick, start=start)


def _close_worker() -> None:
    for _, env in _WORKER.get("built", {}).values():
        env.close()
    _WORKER.clear()


def _bars(configs: Sequence[Configuration], total: int, enabled: bool | None) -> list[Any]:
    from tqdm.auto import tqdm

    disable = None if enabled is None else not enabled  # None: tqdm shows bars only on a terminal
    width = max(len(c.label) for c in configs)
    return [
        tqdm(total=total, desc=c.label.ljust(width), unit="ep", position=i, leave=True, disable=disable,
             dynamic_ncols=True)
        for i, c in enumerate(configs)
    ]  # fmt: skip


def run_records(
    configs: Sequence[Configuration],
    seeds: Sequence[int],
    episodes: int,
    workers: int = 1,
    progress: bool | None = False,
    on_done: Callable[[str, list[EpisodeRecord]], None] | None = None,
) -> dict[str, list[EpisodeRecord]]:
    """label -> the configuration's records, seed-major in episode order (see the module docstring).

    ``progress``: True shows the bars, None shows them when stderr is a terminal, False hides them.

    Raises:
        ValueError: ``episodes`` < 1, ``workers`` < 1, or no configuration.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    if not configs:
        raise ValueError("no configuration to evaluate")
    total = episodes * len(seeds)
    bars = _bars(configs, total, progress)
    pieces: dict[int, list[tuple[Chunk, list[EpisodeRecord]]]] = {i: [] for i in range(len(configs))}
    done_episodes = [0] * len(configs)
    out: dict[str, list[EpisodeRecord]] = {}

    def finish(index: int) -> None:
        records = [r for _, rs in sorted(pieces[index], key=lambda p: (seeds.index(p[0][1]), p[0][2])) for r in rs]
        out[configs[index].label] = records
        if on_done is not None:
            on_done(configs[index].label, records)

    work = chunks(len(configs), list(seeds), episodes, workers)
    try:
        if workers == 1 or len(work) == 1 or _jax_running():
            ticks: queue.SimpleQueue[int] = queue.SimpleQueue()
            _init_worker(configs, ticks)
            try:
                for chunk in work:
                    result = _run_chunk(chunk)
                    while not ticks.empty():
                        bars[ticks.get()].update(1)
                    pieces[chunk[0]].append(result)
                    done_episodes[chunk[0]] += chunk[3] - chunk[2]
                    if done_episodes[chunk[0]] == total:
                        finish(chunk[0])
            finally:
                _close_worker()
        else:
            _run_parallel(configs, work, workers, bars, pieces, done_episodes, total, finish)
    finally:
        for bar in bars:
            bar.close()
    return {c.label: out[c.label] for c in configs}


def _jax_running() -> bool:
    """Whether JAX has started its backend (and its threads) in this process, so that a fork may deadlock."""
    if "jax" not in sys.modules:
        return False
    try:
        from jax._src import xla_bridge
    except ImportError:
        return True
    check = getattr(xla_bridge, "backends_are_initialized", None)
    return True if check is None else bool(check())


def _run_parallel(
    configs: Sequence[Configuration],
    work: list[Chunk],
    workers: int,
    bars: list[Any],
    pieces: dict[int, list[tuple[Chunk, list[EpisodeRecord]]]],
    done_episodes: list[int],
    total: int,
    finish: Callable[[int], None],
) -> None:
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    context = multiprocessing.get_context(method)
    ticks = context.Queue()
    with ProcessPoolExecutor(
        max_workers=min(workers, len(work)), mp_context=context, initializer=_init_worker, initargs=(configs, ticks)
    ) as pool:
        pending: set[Future] = {pool.submit(_run_chunk, chunk) for chunk in work}
        while pending:
            finished, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            _drain(ticks, bars)
            for future in finished:
                chunk, records = future.result()
                pieces[chunk[0]].append((chunk, records))
                done_episodes[chunk[0]] += chunk[3] - chunk[2]
                if done_episodes[chunk[0]] == total:
                    _drain(ticks, bars)
                    finish(chunk[0])
    _drain(ticks, bars)


def _drain(ticks: Any, bars: list[Any]) -> None:
    while True:
        try:
            bars[ticks.get_nowait()].update(1)
        except queue.Empty:
            return


def table_of(configs: Sequence[Configuration], records: dict[str, list[EpisodeRecord]]) -> pd.DataFrame:
    """One row per episode: label, kind, gains, family, level, fixed_K, seed, episode, steps and every metric."""
    rows = []
    for config in configs:
        for record in records[config.label]:
            rows.append(
                {
                    "label": config.label,
                    "kind": config.kind,
                    "gains": config.gains,
                    "family": config.family,
                    "level": config.level,
                    "fixed_K": np.nan if config.fixed_K is None else config.fixed_K,
                    "seed": record.seed,
                    "episode": record.episode,
                    "steps": record.steps,
                    **episode_metrics(record),
                }
            )
    return pd.DataFrame(rows)


def evaluate(
    configs: Sequence[Configuration],
    seeds: Sequence[int],
    episodes: int,
    workers: int = 1,
    progress: bool | None = False,
    on_done: Callable[[str, list[EpisodeRecord]], None] | None = None,
) -> tuple[pd.DataFrame, dict[str, list[EpisodeRecord]]]:
    """Run every configuration: (:func:`table_of` its records; label -> records in run order)."""
    records = run_records(configs, seeds, episodes, workers, progress, on_done)
    return table_of(configs, records), records
