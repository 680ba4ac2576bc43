"""A stable-baselines3 VecEnv that steps its envs in a few processes, several envs per process, this one included.

SubprocVecEnv runs one process per env and waits for every one each step, so on 2 cores the trainer and
its workers hand the CPU back and forth once per env step. Here the envs are split into ``processes``
contiguous shards: shard 0 steps in this process while the other shards step in one worker process each,
at the same time, and each round trip carries a whole shard. With 8 envs on 2 vCPUs, PPO on the contact
tasks trained at 1.2-2.1x the steps/s of 2 subprocess envs (docs/training.md, session 8).

Each shard is a :class:`~stable_baselines3.common.vec_env.DummyVecEnv`, so resets at episode ends,
``terminal_observation`` and ``reset_infos`` follow SB3's VecEnv convention, and env i sees the same seeds
and actions as env i of a DummyVecEnv of the same factories: the observations are identical
(tests/test_sharded_vec_env.py).
"""

from __future__ import annotations

import itertools
import multiprocessing as mp
import traceback
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper, VecEnv, VecEnvIndices


class WorkerError(RuntimeError):
    """An env in a worker process raised; the message carries the worker's traceback."""


def _serve(venv: DummyVecEnv, command: str, data: Any) -> Any:
    if command == "step":
        venv.step_async(data)
        return venv.step_wait()
    if command == "reset":
        venv._seeds, venv._options = data  # what VecEnv.seed / set_options left for this shard
        observation = venv.reset()
        return observation, venv.reset_infos
    if command == "get_attr":
        return venv.get_attr(*data)
    if command == "set_attr":
        venv.set_attr(*data)
        return [None] * len(data[2])
    if command == "env_method":
        name, args, kwargs, indices = data
        return venv.env_method(name, *args, indices=indices, **kwargs)
    if command == "env_is_wrapped":
        return venv.env_is_wrapped(*data)
    if command == "get_images":
        return venv.get_images()
    raise ValueError(f"unknown command {command!r}")


def _worker(remote, parent_remote, env_fns: CloudpickleWrapper) -> None:
    parent_remote.close()
    venv = None
    try:
        venv = DummyVecEnv(env_fns.var)
        remote.send(("ok", (venv.observation_space, venv.action_space)))
        while True:
            command, data = remote.recv()
            if command == "close":
                break
            try:
                remote.send(("ok", _serve(venv, command, data)))
            except Exception:  # the parent re-raises it; this worker stays usable for close()
                remote.send(("error", traceback.format_exc()))
    except (EOFError, KeyboardInterrupt):
        pass
    except Exception:  # building the envs failed
        remote.send(("error", traceback.format_exc()))
    finally:
        if venv is not None:
            venv.close()
        remote.close()


def shard_bounds(n_envs: int, processes: int) -> list[slice]:
    """The envs of each process: ``processes`` contiguous slices of ``range(n_envs)``, sizes differing by at most
    one, the first process's the largest."""
    if isinstance(processes, bool) or not isinstance(processes, int) or not 1 <= processes <= n_envs:
        raise ValueError(f"processes must be an integer in [1, n_envs={n_envs}], got {processes!r}")
    sizes = [n_envs // processes + (i < n_envs % processes) for i in range(processes)]
    starts = np.cumsum([0, *sizes])
    return [slice(int(a), int(b)) for a, b in itertools.pairwise(starts)]


class ShardedVecEnv(VecEnv):
    """``len(env_fns)`` envs stepped in ``processes`` processes: shard 0 here, the others in worker processes.

    Args:
        env_fns: zero-argument env constructors (picklable with cloudpickle, as for SubprocVecEnv).
        processes: processes that step envs, this one included (1: all here, as a DummyVecEnv).
        start_method: multiprocessing start method; None takes ``forkserver`` where it exists, else ``spawn``
            (SubprocVecEnv's rule).

    Raises:
        ValueError: ``processes`` outside ``[1, len(env_fns)]`` (before any env is built).
        WorkerError: an env raised in a worker (its traceback is the message).
    """

    def __init__(
        self, env_fns: Sequence[Callable[[], gym.Env]], processes: int = 2, start_method: str | None = None
    ) -> None:
        env_fns = list(env_fns)
        self.shards = shard_bounds(len(env_fns), processes)
        if start_method is None:
            start_method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        self.remotes: list[Any] = []
        self.processes: list[Any] = []  # bench reads their CPU time (impedance_gym.bench._subprocess_ids)
        self.closed = False
        self.waiting = False
        self._local_actions: np.ndarray | None = None
        context = mp.get_context(start_method)
        try:
            for shard in self.shards[1:]:
                remote, work_remote = context.Pipe()
                process = context.Process(
                    target=_worker, args=(work_remote, remote, CloudpickleWrapper(env_fns[shard])), daemon=True
                )
                process.start()
                work_remote.close()
                self.remotes.append(remote)
                self.processes.append(process)
            self.local = DummyVecEnv(env_fns[self.shards[0]])  # built while the workers build theirs
            for remote in self.remotes:
                self._receive(remote)  # their spaces: the same factories, so the same spaces as shard 0
        except BaseException:
            self._shutdown()
            raise
        super().__init__(len(env_fns), self.local.observation_space, self.local.action_space)

    @staticmethod
    def _payload(reply: tuple[str, Any]) -> Any:
        """The answer in a worker's ``(status, payload)`` reply; :class:`WorkerError` if it is an error."""
        status, payload = reply
        if status == "error":
            raise WorkerError(f"an env in a worker process raised:\n{payload}")
        return payload

    def _receive(self, remote) -> Any:
        return self._payload(remote.recv())

    def _receive_all(self) -> list[Any]:
        """Every worker's answer, each read even when an earlier one is an error (the pipes stay in step)."""
        replies = [remote.recv() for remote in self.remotes]
        return [self._payload(reply) for reply in replies]

    def _gather(self, local: Any, command: str, data_per_worker: Iterable[Any]) -> list[Any]:
        """Send ``command`` to every worker, then return ``[local(), *their answers]`` (they work meanwhile)."""
        for remote, data in zip(self.remotes, data_per_worker, strict=True):
            remote.send((command, data))
        return self._finish(local)

    def _finish(self, local: Callable[[], Any]) -> list[Any]:
        """``[local(), *the workers' answers]`` to what was sent them; their pipes are read even if ``local`` raises."""
        try:
            first = local()
        finally:
            answers = self._receive_all()
        return [first, *answers]

    @staticmethod
    def _concatenate(observations: list[Any]) -> Any:
        if isinstance(observations[0], dict):
            return {key: np.concatenate([obs[key] for obs in observations]) for key in observations[0]}
        if isinstance(observations[0], tuple):
            return tuple(np.concatenate(parts) for parts in zip(*observations, strict=True))
        return np.concatenate(observations)

    def reset(self):
        def local():
            self.local._seeds, self.local._options = self._seeds[self.shards[0]], self._options[self.shards[0]]
            return self.local.reset(), self.local.reset_infos

        answers = self._gather(local, "reset", ((self._seeds[s], self._options[s]) for s in self.shards[1:]))
        self.reset_infos = [info for _, infos in answers for info in infos]
        self._reset_seeds()
        self._reset_options()
        return self._concatenate([obs for obs, _ in answers])

    def step_async(self, actions: np.ndarray) -> None:
        for remote, shard in zip(self.remotes, self.shards[1:], strict=True):
            remote.send(("step", actions[shard]))
        self._local_actions = actions[self.shards[0]]
        self.waiting = True

    def step_wait(self):
        def local():
            self.local.step_async(self._local_actions)
            return self.local.step_wait()

        self.waiting = False
        results = self._finish(local)
        observations, rewards, dones, infos = zip(*results, strict=True)
        return (
            self._concatenate(list(observations)),
            np.concatenate(rewards),
            np.concatenate(dones),
            [info for shard_infos in infos for info in shard_infos],
        )

    def _route(self, indices: VecEnvIndices) -> dict[int, list[tuple[int, int]]]:
        """``{shard: [(position in indices, index within the shard), ...]}`` of the global ``indices``."""
        routed: dict[int, list[tuple[int, int]]] = {}
        for position, i in enumerate(self._get_indices(indices)):
            if not 0 <= i < self.num_envs:
                raise IndexError(f"env index {i} out of range for {self.num_envs} envs")
            shard = next(k for k, s in enumerate(self.shards) if s.start <= i < s.stop)
            routed.setdefault(shard, []).append((position, i - self.shards[shard].start))
        return routed

    def _per_env(self, command: str, local: Callable[[list[int]], list[Any]], data, indices) -> list[Any]:
        """One answer per env of ``indices``, in their order (DummyVecEnv's), each from the process holding it."""
        answers: dict[int, Any] = {}
        for shard, members in self._route(indices).items():
            local_indices = [i for _, i in members]
            if shard == 0:
                shard_answers = local(local_indices)
            else:
                remote = self.remotes[shard - 1]
                remote.send((command, data(local_indices)))
                shard_answers = self._receive(remote)
            answers.update(zip((position for position, _ in members), shard_answers, strict=True))
        return [answers[position] for position in sorted(answers)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._per_env("get_attr", lambda i: self.local.get_attr(attr_name, i), lambda i: (attr_name, i), indices)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        def local(i: list[int]) -> list[Any]:
            self.local.set_attr(attr_name, value, i)
            return [None] * len(i)

        self._per_env("set_attr", local, lambda i: (attr_name, value, i), indices)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return self._per_env(
            "env_method",
            lambda i: self.local.env_method(method_name, *method_args, indices=i, **method_kwargs),
            lambda i: (method_name, method_args, method_kwargs, i),
            indices,
        )

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return self._per_env(
            "env_is_wrapped",
            lambda i: self.local.env_is_wrapped(wrapper_class, i),
            lambda i: (wrapper_class, i),
            indices,
        )

    def get_images(self) -> Sequence[np.ndarray | None]:
        answers = self._gather(self.local.get_images, "get_images", (None for _ in self.remotes))
        return [image for images in answers for image in images]

    def _shutdown(self) -> None:
        for remote in self.remotes:
            try:
                remote.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for process in self.processes:
            process.join(timeout=10)
            if process.is_alive():
                process.terminate()
        if getattr(self, "local", None) is not None:
            self.local.close()

    def close(self) -> None:
        if self.closed:
            return
        if self.waiting:  # collect the workers' pending step so that they read the close command
            for remote in self.remotes:
                remote.recv()
        self._shutdown()
        self.closed = True
