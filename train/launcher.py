"""Many independent training runs at once: local processes by default, Ray with ``--launcher ray``.

A job is one ``impedance-gym train`` command line for one (gains, seed) pair
(:func:`impedance_gym.train.command.expand_jobs` builds them). Every launcher
runs it the same way, as a fresh ``python -m impedance_gym.cli`` process
whose output goes to ``<job out>/train.log``, so a job behaves exactly as if
it had been typed, and a crash or a kill of one job leaves the others alone.

The Ray launcher needs the ``ray`` extra; on a cluster every node must see
the same interpreter path and the output directory (a shared file system).
"""

from __future__ import annotations

import dataclasses
import os
import shlex
import subprocess
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import NamedTuple, Protocol

from .exceptions import TrainingError

LAUNCHERS = ("local", "ray")
LOG_FILE = "train.log"


@dataclasses.dataclass(frozen=True)
class Job:
    """One run to launch.

    Attributes:
        name: short label, e.g. ``"variable_kd_seed0"``.
        argv: arguments of ``impedance-gym`` (starting with ``train``).
        out: the run directory (the job's ``--out``).
        cpus: CPUs the job uses (its ``--n-envs``), for schedulers.
    """

    name: str
    argv: tuple[str, ...]
    out: Path
    cpus: int = 1

    def process_argv(self) -> list[str]:
        """The full process command: this interpreter running ``impedance_gym.cli``."""
        return [sys.executable, "-m", "impedance_gym.cli", *self.argv]

    @property
    def command(self) -> str:
        """The job as a shell command line."""
        return shlex.join(["impedance-gym", *self.argv])


class JobResult(NamedTuple):
    """How a job ended: its exit status (0 is success), wall time (s) and log file."""

    job: Job
    returncode: int
    seconds: float
    log: Path


def run_job_process(argv: Sequence[str], out: str) -> tuple[int, float]:
    """Run one job's process to completion, output to ``out/train.log``; return (exit status, seconds)."""
    Path(out).mkdir(parents=True, exist_ok=True)
    began = time.perf_counter()
    with open(Path(out) / LOG_FILE, "ab") as log:
        result = subprocess.run(list(argv), stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, check=False)
    return result.returncode, time.perf_counter() - began


class Launcher(Protocol):
    def run(self, jobs: Sequence[Job]) -> list[JobResult]:
        """Run every job to completion; results in the order of ``jobs``."""
        ...


class LocalLauncher:
    """Jobs as local processes, at most ``max_parallel`` at a time (default: CPUs // CPUs per job, at least 1)."""

    def __init__(self, max_parallel: int | None = None) -> None:
        if max_parallel is not None and max_parallel < 1:
            raise TrainingError(f"max_parallel must be >= 1, got {max_parallel}")
        self.max_parallel = max_parallel

    def run(self, jobs: Sequence[Job]) -> list[JobResult]:
        if not jobs:
            return []
        workers = self.max_parallel or max(1, (os.cpu_count() or 1) // max(job.cpus for job in jobs))
        with ThreadPoolExecutor(max_workers=workers) as pool:
            outcomes = list(pool.map(lambda job: run_job_process(job.process_argv(), str(job.out)), jobs))
        return [
            JobResult(job, code, seconds, job.out / LOG_FILE)
            for job, (code, seconds) in zip(jobs, outcomes, strict=True)
        ]


class RayLauncher:
    """Jobs as Ray tasks (one CPU per env of the job, at most the cluster's CPUs), on the Ray instance at ``address``.

    If Ray is already initialised in this process (``ray.init(...)``), that
    instance is used; otherwise ``ray.init(address=address)`` starts or joins one.
    """

    def __init__(self, address: str | None = None) -> None:
        try:
            import ray
        except ImportError as error:
            raise TrainingError("--launcher ray needs ray: pip install 'impedance_gym[ray]'") from error
        self._ray = ray
        self.address = address

    def run(self, jobs: Sequence[Job]) -> list[JobResult]:
        ray = self._ray
        if not ray.is_initialized():
            ray.init(address=self.address, include_dashboard=False, log_to_driver=False)
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))  # a job asking for more would never start
        pending = [
            ray.remote(num_cpus=min(job.cpus, cpus))(run_job_process).remote(job.process_argv(), str(job.out))
            for job in jobs
        ]
        outcomes = ray.get(pending)
        return [
            JobResult(job, code, seconds, job.out / LOG_FILE)
            for job, (code, seconds) in zip(jobs, outcomes, strict=True)
        ]


def make_launcher(name: str, max_parallel: int | None = None, ray_address: str | None = None) -> Launcher:
    """The launcher called ``name`` (one of :data:`LAUNCHERS`)."""
    if name == "local":
        return LocalLauncher(max_parallel)
    if name == "ray":
        return RayLauncher(ray_address)
    raise TrainingError(f"unknown launcher {name!r}; choose one of {list(LAUNCHERS)}")
