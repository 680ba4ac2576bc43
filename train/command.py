"""``impedance-gym train``: its arguments and what it does with them.

This module imports only the standard library at import time, so that
``impedance-gym --help`` stays fast; training code is imported when it runs.
The three modes are in :data:`DESCRIPTION`.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path
from typing import Any

DESCRIPTION = """\
Train stable-baselines3 agents on impedance_gym environments. Hyperparameters come from
impedance_gym/train/hyperparams/<Env>/<algo>.yml; every run records config.yaml, command.txt
and provenance.json (git commit, package versions) beside its checkpoints, best and final models,
evaluations and TensorBoard logs.

  one run:    impedance-gym train --env ID --algo ALGO --gains MODE --seed S --steps N --n-envs K --out DIR
              (without --algo: the env's default, the YAML that says 'default: true';
              add --resume to continue DIR's last checkpoint)
  many runs:  --seeds 0 1 2 and/or several --gains launch one job per (gains, seed) into
              DIR/<gains>_seed<S>/ (--launcher local, the default, or ray); summary in DIR/jobs.json
  export:     impedance-gym train --export NAME --out RUN_DIR ships the run as policies/pretrained/NAME/
"""

ALGO_CHOICES = ("ppo", "sac", "td3", "sbx_sac", "sbx_crossq")  # policies.artifacts.ALGOS, kept import-free
GAINS_CHOICES = ("fixed", "variable_k", "variable_kd", "variable_full")
EXIT_BAD_INPUT = 2
EXIT_JOB_FAILED = 1


def key_value(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` with VALUE read as YAML (``n_steps=256``, ``surface_noise=0.02``, ``policy_kwargs=dict(...)``)."""
    import yaml

    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key, yaml.safe_load(value)


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``impedance-gym train``."""
    run = parser.add_argument_group("the run")
    run.add_argument("--env", metavar="ID", help="environment id, e.g. impedance_gym/UnitMass-v0")
    run.add_argument(
        "--algo",
        metavar="ALGO",
        help=f"one of {', '.join(ALGO_CHOICES)} (default: the env's, the YAML that says 'default: true')",
    )
    run.add_argument(
        "--gains",
        nargs="+",
        metavar="MODE",
        default=None,
        help=f"gains mode(s): {', '.join(GAINS_CHOICES)} (default variable_kd); several launch one job each",
    )
    run.add_argument("--seed", type=int, default=None, help="seed of a single run (default 0)")
    run.add_argument("--seeds", type=int, nargs="+", default=None, metavar="S", help="launch one job per seed")
    run.add_argument(
        "--steps", type=int, default=None, help="total environment steps (default: the YAML's n_timesteps)"
    )
    run.add_argument("--n-envs", type=int, default=None, help="vectorised envs, subprocesses when > 1 (default: YAML)")
    run.add_argument("--out", required=True, metavar="DIR", help="run directory (or the jobs' parent directory)")
    run.add_argument(
        "--resume",
        action="store_true",
        help="continue DIR's last checkpoint (its config.yaml rules); with several jobs, each continues or starts "
        "and finished runs are skipped",
    )
    run.add_argument(
        "--env-kwargs",
        nargs="+",
        type=key_value,
        default=[],
        metavar="KEY=VALUE",
        help="gym.make keyword arguments, values read as YAML",
    )
    run.add_argument(
        "--hyperparams",
        nargs="+",
        type=key_value,
        default=[],
        metavar="KEY=VALUE",
        help="override the YAML's hyperparameters (rl-zoo3 keys), values read as YAML",
    )
    run.add_argument("--eval-freq", type=int, default=None, help="steps between evaluations (0: none)")
    run.add_argument("--n-eval-episodes", type=int, default=None, help="episodes per evaluation")
    run.add_argument("--checkpoint-freq", type=int, default=None, help="steps between checkpoints (0: none)")
    run.add_argument(
        "--vec-env",
        choices=("subproc", "dummy", "sharded", "vector"),  # config.VEC_ENVS, kept import-free
        default=None,
        help="vectorisation; sharded: the envs split over --processes processes; vector: the env's own batched "
        "VectorEnv (UnitMass-v0) (default: YAML)",
    )
    run.add_argument(
        "--processes",
        type=int,
        default=None,
        help="--vec-env sharded: processes that step envs, this one included, at most the CPUs (default: YAML, 2)",
    )
    run.add_argument(
        "--torch-threads", type=int, default=None, help="torch intra-op threads, at most the CPUs (default: YAML, 1)"
    )
    bar = run.add_mutually_exclusive_group()
    bar.add_argument(
        "--progress-bar",
        dest="progress_bar",
        action="store_true",
        default=None,
        help="show a progress bar (default: when stdout is a terminal)",
    )
    bar.add_argument("--no-progress-bar", dest="progress_bar", action="store_false")
    run.add_argument("--verbose", type=int, default=1, help="0 quiet, 1 evaluations and checkpoints, 2 SB3 tables")
    jobs = parser.add_argument_group("many runs")
    jobs.add_argument("--launcher", choices=("local", "ray"), default="local", help="how jobs run (default: local)")
    jobs.add_argument("--max-parallel", type=int, default=None, help="local launcher: jobs at a time")
    jobs.add_argument("--ray-address", default=None, help="ray launcher: cluster address (default: start a local one)")
    export = parser.add_argument_group("export")
    export.add_argument(
        "--export",
        metavar="NAME",
        default=None,
        help="instead of training, ship the run in --out as pretrained agent NAME",
    )
    export.add_argument("--export-to", metavar="DIR", default=None, help="parent folder (default: policies/pretrained)")
    export.add_argument("--snapshot", choices=("best", "final"), default="best", help="which model to export")
    export.add_argument("--overwrite", action="store_true", help="replace an existing agent of that name")


def _fail(message: str) -> int:
    print(f"impedance-gym train: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


RUN_SETTINGS = ("eval_freq", "n_eval_episodes", "checkpoint_freq", "vec_env", "processes", "torch_threads")
"""The command-line options that set a run's own settings (``run:`` in the YAML)."""


def _run_settings(args: argparse.Namespace) -> dict[str, int | str]:
    return {key: getattr(args, key) for key in RUN_SETTINGS if getattr(args, key) is not None}


def job_argv(args: argparse.Namespace, gains: str | None, seed: int | None, out: Path) -> list[str]:
    """The ``impedance-gym`` arguments of one run with these options (what ``command.txt`` records)."""
    argv = ["train"]
    for flag, value in (
        ("--env", args.env),
        ("--algo", args.algo),
        ("--gains", gains),
        ("--seed", seed),
        ("--steps", args.steps),
        ("--n-envs", args.n_envs),
        ("--eval-freq", args.eval_freq),
        ("--n-eval-episodes", args.n_eval_episodes),
        ("--checkpoint-freq", args.checkpoint_freq),
        ("--vec-env", args.vec_env),
        ("--processes", args.processes),
        ("--torch-threads", args.torch_threads),
    ):
        if value is not None:
            argv += [flag, str(value)]
    for flag, pairs in (("--env-kwargs", args.env_kwargs), ("--hyperparams", args.hyperparams)):
        if pairs:
            argv += [flag, *(f"{key}={json.dumps(value)}" for key, value in pairs)]
    argv += ["--out", str(out)]
    if args.resume:
        argv.append("--resume")
    if args.progress_bar:
        argv.append("--progress-bar")
    if args.verbose != 1:
        argv += ["--verbose", str(args.verbose)]
    return argv


def expand_jobs(args: argparse.Namespace) -> list:
    """One :class:`~impedance_gym.train.launcher.Job` per (gains, seed), in ``--out/<gains>_seed<S>``."""
    from .launcher import Job

    root = Path(args.out)
    gains_modes = args.gains or ["variable_kd"]
    seeds = args.seeds if args.seeds is not None else [args.seed if args.seed is not None else 0]
    jobs = []
    for gains in gains_modes:
        for seed in seeds:
            out = root / f"{gains}_seed{seed}"
            # Children draw no progress bar: their output is a log file. With --resume each job continues
            # from where its own run stands, so an interrupted campaign re-runs with the same command.
            state = run_state(out) if args.resume else "new"
            if state == "finished":
                continue
            child = argparse.Namespace(**{**vars(args), "progress_bar": False, "resume": state == "partial"})
            if child.resume:  # the run's saved config.yaml rules: pass only what --resume accepts
                child = argparse.Namespace(**{**vars(child), "env_kwargs": [], "hyperparams": [],
                                              **dict.fromkeys(RUN_SETTINGS)})  # fmt: skip
            jobs.append(Job(f"{gains}_seed{seed}", tuple(job_argv(child, gains, seed, out)), out, args.n_envs or 1))
    return jobs


def run_state(out: Path) -> str:
    """``"finished"`` (a final model), ``"partial"`` (a checkpoint, no final model) or ``"new"`` (neither) for
    the run directory ``out``; a run that never reached a checkpoint counts as new only if it has no config."""
    from ..policies.artifacts import read_snapshot
    from .run import RunLayout

    layout = RunLayout(Path(out))
    if read_snapshot(layout.final) is not None:
        return "finished"
    if read_snapshot(layout.checkpoints) is not None or layout.config.is_file():
        return "partial"
    return "new"


def _launch(args: argparse.Namespace) -> int:
    from .config import resolve_config
    from .launcher import make_launcher

    if args.seed is not None:
        return _fail("--seed and --seeds are exclusive; list every seed in --seeds")
    if not args.resume:  # fail fast, before any process starts, on bad input common to every job
        for gains in args.gains or ["variable_kd"]:
            resolve_config(
                args.env,
                args.algo,
                gains,
                env_kwargs=dict(args.env_kwargs),
                hyperparams=dict(args.hyperparams),
                run=_run_settings(args),
            )
    jobs = expand_jobs(args)
    launcher = make_launcher(args.launcher, args.max_parallel, args.ray_address)
    if args.resume:
        skipped = len(args.gains or ["variable_kd"]) * len(args.seeds or [0]) - len(jobs)
        print(f"--resume: {skipped} runs already finished, {len(jobs)} to start or continue", flush=True)
    print(f"launching {len(jobs)} jobs with the {args.launcher} launcher into {args.out}", flush=True)
    results = launcher.run(jobs)
    summary = [
        {
            "name": r.job.name,
            "out": str(r.job.out),
            "command": r.job.command,
            "returncode": r.returncode,
            "seconds": round(r.seconds, 1),
            "log": str(r.log),
        }
        for r in results
    ]
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "jobs.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    failed = [r for r in results if r.returncode != 0]
    for r in results:
        status = "ok" if r.returncode == 0 else f"FAILED (exit {r.returncode}, see {r.log})"
        print(f"{r.job.name}: {status}, {r.seconds:.1f} s", flush=True)
    return EXIT_JOB_FAILED if failed else 0


def _single(args: argparse.Namespace) -> int:
    from .config import resolve_config
    from .run import resume_config, train

    gains = args.gains[0] if args.gains else None
    seed = args.seed
    out = Path(args.out)
    command = shlex.join(["impedance-gym", *job_argv(args, gains, seed, out)])
    if args.resume:
        if args.env_kwargs or args.hyperparams or _run_settings(args):
            return _fail("--resume takes the saved config.yaml; only --steps may change")
        config = resume_config(
            out, steps=args.steps, env_id=args.env, algo=args.algo, gains=gains, seed=seed, n_envs=args.n_envs
        )
    else:
        config = resolve_config(
            args.env,
            args.algo,
            gains or "variable_kd",
            0 if seed is None else seed,
            args.steps,
            args.n_envs,
            dict(args.env_kwargs),
            dict(args.hyperparams),
            _run_settings(args),
        )
    progress = sys.stdout.isatty() if args.progress_bar is None else args.progress_bar
    result = train(config, out, resume=args.resume, command=command, progress_bar=progress, verbose=args.verbose)
    if args.verbose:
        print(f"done: {result.timesteps} steps in {result.out} ({result.steps_per_second:.0f} steps/s)", flush=True)
    return 0


def _export(args: argparse.Namespace) -> int:
    from .export import export_run

    dest = export_run(args.out, args.export, args.export_to, args.snapshot, args.overwrite)
    print(f"exported {args.out} ({args.snapshot}) -> {dest}", flush=True)
    return 0


def run_train_command(args: argparse.Namespace) -> int:
    """Run ``impedance-gym train``; bad input prints ``impedance-gym train: error: ...`` and returns 2."""
    from .exceptions import AgentArtifactError, TrainingError

    many = args.seeds is not None or (args.gains is not None and len(args.gains) > 1)
    try:
        if args.export is not None:
            return _export(args)
        if not args.resume and args.env is None:
            return _fail("--env is required (unless --resume or --export)")
        return _launch(args) if many else _single(args)
    except (TrainingError, AgentArtifactError, FileExistsError) as error:
        return _fail(str(error))
