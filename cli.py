"""The ``impedance-gym`` command line.

Each subcommand imports the module that implements it only when it runs, so
``impedance-gym --help`` stays fast and does not load robosuite or torch.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

QUIET_HINT = "(robosuite's start-up warnings are hidden; IMPEDANCE_GYM_ROBOSUITE_WARNINGS=1 shows them)"


def _fail(command: str, message: str) -> int:
    """One clear line on stderr and exit status 2."""
    print(f"impedance-gym {command}: {message}", file=sys.stderr)
    return 2


def _env_problem(env_id: str) -> str:
    """Why ``env_id`` is not a registered env ("" when it is)."""
    import gymnasium as gym

    from . import register_envs

    register_envs()
    try:
        gym.spec(env_id)
    except gym.error.Error as error:
        return f"unknown env {env_id!r} ({error})"
    return ""


def _finished_line(label: str, records: list, started: float) -> str:
    """One line per finished configuration: its headline numbers over its episodes."""
    import time

    import numpy as np

    success = np.mean([r.is_success for r in records])
    peak = np.mean([r.force.max() for r in records])
    ret = np.mean([r.episode_return for r in records])
    return (
        f"done {label}: success {success:.2f}, mean peak force {peak:.1f} N, mean return {ret:.1f} "
        f"({len(records)} episodes, {time.perf_counter() - started:.0f} s)"
    )


def _terminal_table(results: dict) -> str:
    """A short table: configuration, success, peak force and return, means [95 % CI]."""
    rows = {(r["label"], r["metric"]): r for r in results["summary"]}
    labels = [c["label"] for c in results["configurations"]]
    columns = (("success", "success", ".2f"), ("peak_force", "peak force, N", ".1f"), ("return", "return", ".1f"))

    def cell(label: str, metric: str, fmt: str) -> str:
        r = rows.get((label, metric))
        if r is None or not r["n"] or r["mean"] is None:
            return "-"
        return f"{r['mean']:{fmt}} [{r['mean_low']:{fmt}}, {r['mean_high']:{fmt}}]"

    table = [["configuration", "n"] + [title for _, title, _ in columns]]
    for label in labels:
        n = rows.get((label, "success"), {}).get("n", 0)
        table.append([label, str(n)] + [cell(label, metric, fmt) for metric, _, fmt in columns])
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
    lines = [
        "  ".join(v.ljust(w) if i == 0 else v.rjust(w) for i, (v, w) in enumerate(zip(row, widths, strict=True)))
        for row in table
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _print_summary(command: str, results: dict, out: str, started: float) -> None:
    import time

    print()
    print(_terminal_table(results))
    print()
    for line in results.get("headline", []):
        print("-", line.replace("**", ""))
    for sentence in results.get("robustness", {}).get("verdicts", []):
        print("- robustness:", sentence.replace("**", ""))
    if "guard" in results:
        print("- passivity guard:", results["guard"]["summary"])
    wall = time.perf_counter() - started
    stages = results["settings"].get("stage_seconds", {})
    rollouts = stages.get("rollouts", 0.0)
    statistics = stages.get("statistics", 0.0)
    report = stages.get("plots", 0.0) + stages.get("report", 0.0)
    rest = max(0.0, wall - rollouts - statistics - report)
    print(
        f"{command}: {wall:.1f} s wall: rollouts {rollouts:.1f} s, statistics {statistics:.1f} s, plots and report "
        f"{report:.1f} s, start-up and the rest {rest:.1f} s ({100 * (wall - rollouts) / wall:.0f} % not rollouts)"
    )
    import resource

    own, workers = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    print(
        f"{command}: CPU time {own.ru_utime + own.ru_stime:.1f} s in this process, "
        f"{workers.ru_utime + workers.ru_stime:.1f} s in the rollout processes"
    )
    print(f"report: {out}/report.html (full text: {out}/report.md)")


def _demo(args: argparse.Namespace) -> int:
    import time

    started = time.perf_counter()
    if args.step_response:
        from .eval.physics.step_response_demo import run_demo as run_step_response

        run_step_response(out_dir=args.out, seconds=args.seconds, inertias=tuple(args.inertia))
        return 0
    if args.episodes < 1:
        return _fail("demo", f"--episodes must be at least 1, got {args.episodes}")
    if args.workers < 1:
        return _fail("demo", f"--workers must be at least 1, got {args.workers}")
    problem = _env_problem(args.env)
    if problem:
        return _fail("demo", problem)
    from .eval.campaign.demo import NoShippedAgentError, demo_configurations, run_demo
    from .eval.report.output import OutputError, check_output

    try:
        configs = demo_configurations(args.env, args.level)  # fails before any rollout
        check_output(args.out, args.overwrite)
    except (NoShippedAgentError, OutputError, ValueError) as error:
        return _fail("demo", str(error))
    from tqdm.auto import tqdm

    print(f"impedance-gym demo: {args.env}, {args.episodes} episodes x seeds {args.seeds} per configuration, "
          f"{args.workers} processes {QUIET_HINT}", flush=True)  # fmt: skip
    results = run_demo(
        env_id=args.env, episodes=args.episodes, seeds=tuple(args.seeds), out=args.out, level=args.level,
        workers=args.workers, progress=None, overwrite=args.overwrite, configs=configs,
        on_done=lambda label, records: tqdm.write(_finished_line(label, records, started)),
    )  # fmt: skip
    _print_summary("demo", results, args.out, started)
    return 0


def _compile(args: argparse.Namespace) -> int:
    from .envs.warm_up import warm_up

    print(f"compiled kernels cached in {warm_up():.0f} s")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from .bench import (
        format_fuzz_table,
        run_controller_bench,
        run_env_bench,
        run_fuzz,
        run_profile,
        run_train_bench,
        run_vector_bench,
    )

    if args.fuzz is not None:
        counts = run_fuzz(args.fuzz, ids=args.ids, chunk=args.chunk, seed=args.seed, progress=args.progress)
        print(f"Soak: {args.fuzz} fuzzed steps per id (random, bang-bang, extreme and zero actions, every gains mode "
              f"and space, random resets), seed {args.seed}:")  # fmt: skip
        print(format_fuzz_table(counts))
        bad = sum(c.crashes + c.non_finite_obs for c in counts.values())
        return 1 if bad else 0
    if args.profile:
        run_profile(ids=args.ids, steps=args.steps if args.steps != 100 else 300, scripted=args.scripted)
        return 0
    everything = not (args.controller or args.envs or args.train or args.vector)
    if args.learner:  # not part of "everything": it takes minutes (sbx compiles its updates)
        from .train.learner_bench import run_learner_bench

        run_learner_bench(ids=args.ids, env_steps=args.steps * 3)
        if everything:
            return 0
    if args.controller or everything:
        run_controller_bench(repeats=args.repeats, batches=args.batches)
    if args.envs or everything:
        run_env_bench(steps=args.steps, rounds=args.rounds, ids=args.ids)
    if args.vector or everything:
        run_vector_bench(num_envs=args.num_envs, rounds=args.rounds)
    if args.train or everything:
        run_train_bench(ids=args.ids, measure=args.train_steps)
    return 0


def _train(args: argparse.Namespace) -> int:
    from .train.command import run_train_command

    return run_train_command(args)


def _sweep_problem(args: argparse.Namespace) -> str:
    """Why the --sweep/--sweep-episodes/--video arguments cannot run ("" when they can), before anything runs."""
    if args.sweep_episodes < 1 or args.video < 0:
        return "--sweep-episodes must be at least 1 and --video at least 0"
    if not args.sweep:
        return ""
    from .eval.robustness import parse_sweeps

    try:
        parse_sweeps(args.sweep, args.env)
    except ValueError as error:
        return str(error)
    return ""


def _guard_problem(args: argparse.Namespace) -> str:
    """Why --guard cannot run on --env ("" when it can, or without --guard)."""
    if not args.guard:
        return ""
    from .eval.report.guard import guard_problem

    return guard_problem(args.env)


def _add_guard_argument(evaluation: argparse.ArgumentParser) -> None:
    evaluation.add_argument(
        "--guard",
        action="store_true",
        help="also run every configuration with the passivity guard (passivity='tank', '<label> +tank') and "
        "compare success, peak force and energy guard on against off",
    )


def _eval(args: argparse.Namespace) -> int:
    import time

    started = time.perf_counter()
    if not args.agents and not args.baseline and not args.oracle:
        return _fail("eval", "give --agents, --baseline and/or --oracle")
    if args.episodes < 1:
        return _fail("eval", f"--episodes must be at least 1, got {args.episodes}")
    if args.workers < 1:
        return _fail("eval", f"--workers must be at least 1, got {args.workers}")
    problem = (
        _env_problem(args.env) or _sweep_problem(args) or _guard_problem(args) or _agents_problem(args)
        or _oracle_problem(args)
    )  # fmt: skip
    if problem:
        return _fail("eval", problem)
    from .eval.report.output import OutputError, check_output
    from .eval.report.pipeline import run_eval

    try:
        check_output(args.out, args.overwrite)
    except OutputError as error:
        return _fail("eval", str(error))
    from tqdm.auto import tqdm

    results = run_eval(  # the rollout workers (or this process, with --workers 1) set torch to one thread
        env_id=args.env,
        agents=args.agents,
        baseline=args.baseline,
        levels=args.fixed_gains,
        episodes=args.episodes,
        seeds=args.seeds,
        out=args.out,
        reps=args.reps,
        grid=args.grid,
        grid_seeds=args.grid_seeds,
        grid_episodes=args.grid_episodes,
        grid_metric=args.grid_metric,
        sweeps=args.sweep,
        sweep_episodes=args.sweep_episodes,
        video=args.video,
        guard=args.guard,
        oracle=args.oracle,
        workers=args.workers,
        progress=None,
        overwrite=args.overwrite,
        on_done=lambda label, records: tqdm.write(_finished_line(label, records, started)),
    )
    _print_summary("eval", results, args.out, started)
    return 0


def _oracle_problem(args: argparse.Namespace) -> str:
    """Why an --oracle run cannot be read or was on another env ("" when all can)."""
    from .eval.configs.configuration import oracle_configurations
    from .eval.oracle import OracleError

    for run_dir in args.oracle:
        try:
            oracle_configurations(args.env, run_dir)
        except (OracleError, ValueError) as error:
            return str(error)
    return ""


def _agents_problem(args: argparse.Namespace) -> str:
    """Why an --agents entry cannot be loaded or was trained on another env ("" when all can)."""
    from .policies import MissingCheckpointError
    from .policies.agent import agent_spec

    for source in args.agents:
        try:
            spec = agent_spec(source)
        except MissingCheckpointError as error:
            return str(error)
        if spec.env_id != args.env:
            return f"agent {source!r} was trained on {spec.env_id!r}, not {args.env!r}"
    return ""


def _grid_override(args: argparse.Namespace):
    """The oracle's ``--grid-K/--grid-zeta/--grid-M`` as a GridOverride, or None when none is given."""
    from .eval.oracle import GridError, GridOverride, parse_group_values

    if not (args.grid_K or args.grid_zeta or args.grid_M):
        return None
    K, M = (dict(parse_group_values(spec) for spec in specs) for specs in (args.grid_K, args.grid_M))
    if args.grid_zeta is not None and not args.grid_zeta:
        raise GridError("--grid-zeta needs at least one value")
    return GridOverride(K=K, damping_ratio=tuple(args.grid_zeta) if args.grid_zeta else None, M=M)


def _parse_env_kwarg(spec: str) -> tuple[str, object]:
    """``"KEY=VALUE"`` -> (key, value), the value read as YAML (numbers, lists, true/false, null, strings)."""
    import yaml

    from .eval.oracle import OracleError

    key, sep, value = spec.partition("=")
    if not sep or not key.isidentifier():
        raise OracleError(f"--env-kwarg must be KEY=VALUE with KEY a Python name, got {spec!r}")
    return key, yaml.safe_load(value)


def _oracle(args: argparse.Namespace) -> int:
    from .eval.oracle import OracleError, OracleSettings, check_out_dir, run_oracle, smoke_settings

    counts = dict(episodes=args.episodes, select_episodes=args.select_episodes, search_episodes=args.search_episodes,
                  search_budget=args.budget, top_k=args.top_k, gains=args.gains, sampler_seed=args.sampler_seed,
                  popsize=args.popsize, reps=args.reps, seeds=tuple(args.seeds), search_metric=args.search_metric,
                  objective=tuple(args.objective) if args.objective else None,
                  force_aware=args.force_aware)  # fmt: skip
    try:
        counts["grid"] = _grid_override(args)
        counts["env_kwargs"] = tuple(_parse_env_kwarg(spec) for spec in args.env_kwarg)
        if args.smoke:
            settings = smoke_settings(
                args.env, gains=args.gains, sampler_seed=args.sampler_seed, objective=counts["objective"],
                grid=counts["grid"], env_kwargs=counts["env_kwargs"], force_aware=args.force_aware,
            )  # fmt: skip
        else:
            settings = OracleSettings(args.env, **counts)
        check_out_dir(args.out)
        results = run_oracle(settings, args.out, log=lambda message: print(message, file=sys.stderr, flush=True))
    except OracleError as error:
        print(f"impedance-gym oracle: {error}", file=sys.stderr)
        return 2
    for sentence in results["verdicts"]:
        print("-", sentence.replace("**", ""))
    for sentence in results.get("trajectory", {}).get("sentences", []):
        print("force-aware trajectory:", sentence.replace("**", ""))
    print(f"env steps: {results['settings']['env_steps']}")
    print(f"report: {args.out}/report.md, {args.out}/report.html")
    return 0


def _campaign_report(args: argparse.Namespace) -> int:
    import time

    from tqdm.auto import tqdm

    from .eval.campaign.report import regenerate
    from .eval.errors import OracleError

    started = time.perf_counter()
    try:
        path = regenerate(
            args.task, args.results, args.re_eval, progress=None,
            on_done=lambda label, records: tqdm.write(_finished_line(label, records, started)),
        )  # fmt: skip
    except OracleError as error:  # CampaignReportError, CampaignError: an unknown campaign, markers, a failed eval
        return _fail("campaign-report", str(error))
    print(f"wrote {path}")
    return 0


def _campaign(args: argparse.Namespace) -> int:
    from .eval.campaign.curves import plot_campaign
    from .eval.errors import OracleError

    try:
        drawn = plot_campaign(args.runs, args.oracle, args.png, args.metric, args.title)
    except OracleError as error:  # CampaignError: no runs, a bad metric; no oracle run there
        return _fail("campaign", str(error))
    for gains, seeds in drawn["curves"].items():
        finals = [values[args.metric][-1] for values in seeds.values()]
        print(f"{gains}: final {args.metric} per seed {[round(v, 3) for v in finals]}")
    print(f"wrote {args.png}")
    return 0


def _paired(args: argparse.Namespace) -> int:
    from .eval.errors import OracleError
    from .eval.stats.paired import paired_report

    try:
        print(paired_report(args.eval, args.reference, args.metric, args.reps))
    except OracleError as error:  # PairingError: no metrics.csv, no single reference; an unknown metric
        return _fail("paired", str(error))
    return 0


def _physics_check(args: argparse.Namespace) -> int:
    from .eval.physics.check import print_report

    print_report()
    return 0


def _noise_probe(args: argparse.Namespace) -> int:
    import itertools

    from .control.exceptions import ImpedanceGymError
    from .eval.physics.noise_probe import check_probe, probe

    problem = _env_problem(args.env)
    if problem:
        return _fail("noise-probe", problem)
    try:
        for std, on in itertools.product(args.std, args.on):
            check_probe(std, on, args.episodes)  # before the table's first line
        print("| residual_scale | std | noise on | broken | success | mean length |\n|---|---|---|---|---|---|")
        for scale, std, on in itertools.product(args.residual_scale, args.std, args.on):
            cell = probe(
                args.env, gains=args.gains, residual_scale=scale, std=std, on=on, episodes=args.episodes,
                seed=args.seed, env_kwargs=dict(args.env_kwargs),
            )  # fmt: skip
            print(
                f"| {scale:g} | {std:g} | {on} | {cell.broken}/{cell.episodes} | {cell.success}/{cell.episodes} "
                f"| {cell.mean_length:.0f} |",
                flush=True,
            )
    except (ImpedanceGymError, ValueError) as error:  # the probe's, the residual wrapper's and the env's own
        return _fail("noise-probe", str(error))
    return 0


def _curves(args: argparse.Namespace) -> int:
    import json

    from .train.curves import plot_curves, read_curves, write_curve

    if args.plot:
        if args.png is None:
            return _fail("curves", "--plot needs --png (the figure to write)")
        plot_curves(read_curves(args.plot), args.png, args.title)
        return 0
    if args.env is None or args.out is None:
        return _fail("curves", "give --env and --out (or --plot FILE ... --png FILE)")
    from .train.config import resolve_config
    from .train.exceptions import TrainingError

    run = {"eval_freq": 0, "checkpoint_freq": 0}
    if args.vec_env:
        run["vec_env"] = args.vec_env
    try:
        hyperparams = json.loads(args.hyperparams)
        config = resolve_config(
            args.env, args.algo, args.gains, args.seed, n_envs=args.n_envs, hyperparams=hyperparams, run=run
        )
    except json.JSONDecodeError as error:
        return _fail("curves", f"--hyperparams must be a JSON object: {error}")
    except TrainingError as error:  # an unknown env, algorithm or gains mode; no hyperparameter YAML
        return _fail("curves", str(error))
    for row in write_curve(config, args.out, args.seconds, args.every, args.episodes, args.label):
        print(json.dumps(row), flush=True)
    return 0


def _gain_limits(args: argparse.Namespace) -> int:
    problem = _env_problem(args.env)
    if problem:
        return _fail("gain-limits", problem)
    from .envs.gain_limits import NoRobotLoadsError, print_report

    try:
        print_report(args.robots, args.env, args.seeds)
    except NoRobotLoadsError as error:
        return _fail("gain-limits", str(error))
    return 0


ORACLE_DESCRIPTION = """\
Can a gain schedule beat the best fixed gains on a task's scripted trajectory (issue #12)? On the same
seeded episodes, the task's scripted baseline (trajectory unchanged, in a variable gains mode) runs with:
  best fixed: a grid over per-axis-group K* (and zeta; M* in variable_full), best on the selection episodes;
  hand schedule: the task's hand-written phase/force schedule (policies/schedules.py);
  optimised schedule: the same schedule family searched by optuna's CMA-ES (warm-started at the hand
    schedule) on the search episodes within --budget env steps; its --top-k trials re-run on the selection
    episodes.
The best schedule (hand or optimised, on the selection episodes) is judged against the best fixed gains on
--episodes evaluation episodes that no choice saw: a gap on a headline metric is an improvement of >= 20 %
relative, with the 95 % bootstrap CI of the paired difference excluding 0. Writes metrics.csv, summary.csv,
gaps.csv, grid.csv, search.csv, results.json, bars.png, gains_vs_force.png, report.md and report.html.
When the task's card names a force-aware trajectory family (issue 27; --no-force-aware skips it), two more
lines run with it: the fixed gains and its params searched jointly by CMA-ES from the best grid point, and
the schedule family and its params jointly from the best schedule, each with the same --budget. Each headline
metric then gets "trajectory-proof gap" (the best schedule beats the best fixed gains with the best
trajectory by the gap rule), "trajectory gap" (a scripted-trajectory gap the trajectory closes) or "no gap";
search_fixed_traj.csv and search_schedule_traj.csv hold their trials.
Episode i of seed s is reset with seed 1000*s + i; --seeds gives the evaluation, selection and search seeds.

Example:
  impedance-gym oracle --env impedance_gym/UnitMass-v0 --episodes 50 --out runs/oracle/unitmass
  impedance-gym oracle --env impedance_gym/Wipe-v0 --grid-K vertical=150,300,600,1200 --grid-zeta 0.7 1.4
      (groups or zeta left out keep the default grid: 3 x 3 lateral x vertical K*, or 10 K* x 4 zeta on UnitMass)
"""


EVAL_DESCRIPTION = """\
Evaluate configurations on one task over the same episodes and write a run directory (metrics.csv,
summary.csv, results.json, headline.png, bars.png, bars_detail.png, profiles.png, stiffness_vs_contact.png,
report.md, report.html).

Configurations:
  each --agents entry (a shipped name or a run/agent folder), with its own gains as trained;
  each agent that learns gains, with K* held at each --fixed-gains level (FixedGainsWrapper; damping ratio
    and M* at the env's default fixed values);
  with --baseline, the task's scripted policy in a gains='fixed' env at each level (default K* if none).
Levels: low, medium, high (1/3, 1, 3 times the env's default fixed K*, clipped to the gain bounds) or numbers
in N/m. Agents trained with fixed gains are just further --agents. --grid K ... adds a "best fixed"
configuration per gain-learning agent and for the baseline: the K* with the best mean --grid-metric on
--grid-seeds (held out: they must differ from --seeds).

Robustness (--sweep NAME ...): every configuration again at each size of each sweep, over --sweep-episodes
episodes of each seed: model_error (pinocchio model, masses x0.8, x1, x1.2; friction unmodelled), ft_noise
(F/T noise std 0-5 N), ft_delay (F/T delay 0-20 physics steps of 2 ms), hole_error (PegInHole's hole-position
error 0-10 mm). NAME=TOKEN,TOKEN picks sizes (e.g. ft_noise=0,2). Writes robustness.csv, robustness.json,
robustness_<sweep>.png and a Robustness section. --video N renders each configuration's first N episodes to
videos/*.mp4 (offscreen; needs imageio-ffmpeg, the eval extra).

Passivity guard (--guard): every configuration again with passivity='tank' (the energy tank, labelled
'<label> +tank'; arm envs only) on the same episodes, and a "Passivity guard" section: success, peak force
and energy guard on against off, with 95 % CIs and the tank's energy.

Statistics: mean with a 95 % bootstrap CI per metric (n beside it), IQM and probability of improvement of
the first learned-gain agent (rliable's estimators, vectorised); a metric is won significantly when the
winner's CI overlaps no other. Episode i of seed s is reset with seed 1000*s + i. Rollouts run in --workers
processes with a progress bar per configuration; an --out that already holds a run needs --overwrite.

Example:
  impedance-gym eval --env impedance_gym/UnitMass-v0 --agents runs/unitmass_sac/variable_kd_seed0 \\
      runs/unitmass_sac/fixed_seed0 --baseline --fixed-gains low medium high --episodes 50 --seeds 0 1 2 \\
      --out runs/eval/unitmass
"""


def _add_robustness_arguments(evaluation: argparse.ArgumentParser) -> None:
    evaluation.add_argument(
        "--sweep",
        nargs="+",
        default=[],
        metavar="NAME",
        help="robustness sweeps: model_error, ft_noise, ft_delay, hole_error (PegInHole), each NAME or "
        "NAME=TOKEN,TOKEN (default: none)",
    )
    evaluation.add_argument(
        "--sweep-episodes", type=int, default=10, help="episodes per seed at each sweep size (default: %(default)s)"
    )
    evaluation.add_argument(
        "--video", type=int, default=0, metavar="N", help="render each configuration's first N episodes to MP4"
    )


DEMO_EPISODES = 60
"""Default of ``demo --episodes`` (the same as impedance_gym.eval.campaign.demo.DEMO_EPISODES; a test checks it)."""
DEMO_ENV = "impedance_gym/UnitMass-v1"
"""Default of ``demo --env`` (the same as impedance_gym.eval.campaign.demo.DEMO_ENV; a test checks it). Kept here so
that ``--help`` does not import robosuite."""


def _add_run_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--workers", type=int, default=2, help="rollout processes (default: %(default)s)")
    parser.add_argument("--overwrite", action="store_true", help="replace a run already in --out (else refused)")


GAIN_LIMIT_ROBOTS = ("Panda", "Sawyer", "IIWA", "UR5e", "Kinova3")
"""Default of ``gain-limits --robots`` (impedance_gym.envs.gain_limits.ROBOTS; a test checks it), kept here so that
``--help`` does not import robosuite."""
NOISE_TARGETS = ("all", "trajectory", "gains")
"""Choices of ``noise-probe --on`` (impedance_gym.eval.physics.noise_probe.NOISE_TARGETS; a test checks it)."""


def _add_tool_commands(commands: argparse._SubParsersAction) -> None:
    """The subcommands that regenerate documented figures and tables, and the measurement tools."""
    from .train.command import key_value

    report = commands.add_parser(
        "campaign-report",
        help="regenerate one campaign's section of docs/results.md (its eval, table and figures)",
        description="Regenerate TASK's campaign section of the results file: run the campaign's impedance-gym eval "
        "(shipped agents, the oracle's best fixed gains and best schedule, the scripted baseline) unless its output "
        "folder already holds one, then write the section between '<!-- campaign-report TASK -->' and "
        "'<!-- /campaign-report TASK -->' (budget, commands, headline metrics with 95 % CIs, paired differences "
        "against the best fixed gains, the share of the oracle's gap each closes) and draw its three figures "
        "beside the results file. It needs the campaign's training runs and oracle run on disk. TASK is a "
        "campaign name on a task card (e.g. unitmass_v1_2M, peginhole_v1_res005, wipe_v1_res005).",
    )
    report.add_argument("task", metavar="TASK", help="a campaign name on a task card")
    report.add_argument("--results", default="docs/results.md", help="the results file (default: %(default)s)")
    report.add_argument("--re-eval", action="store_true", help="run the evaluation again even if it exists")
    report.set_defaults(handler=_campaign_report)

    campaign = commands.add_parser(
        "campaign",
        help="a campaign's learning curves (learned against fixed gains) beside its oracle's lines",
        description="Draw the training evaluations of every <gains>_seed<S> run under --runs (RUNS/<gains>_seed<S>/"
        "eval/evaluations.npz) as learning curves per gains mode, the mean over seeds and each seed thin, with the "
        "oracle run's best fixed gains and best schedule as horizontal lines at their evaluation means.",
    )
    campaign.add_argument("--runs", required=True, help="the campaign's train --out folder (<gains>_seed<S>/ runs)")
    campaign.add_argument("--oracle", default=None, help="the task's oracle run folder (its lines); optional")
    campaign.add_argument("--metric", default="success", help="success or return (default: %(default)s)")
    campaign.add_argument("--png", required=True, help="output figure")
    campaign.add_argument("--title", default="")
    campaign.set_defaults(handler=_campaign)

    paired = commands.add_parser(
        "paired",
        help="paired differences of an eval's configurations against one reference, as a markdown table",
        description="Pair every configuration of an impedance-gym eval run with the reference on the same episodes "
        "(seed, episode) and print the mean difference other - reference with its 95 % bootstrap CI (bold: the "
        "CI excludes 0), from EVAL/metrics.csv.",
    )
    paired.add_argument("--eval", required=True, help="an impedance-gym eval --out folder (its metrics.csv)")
    paired.add_argument("--reference", required=True, help="the start of the reference configuration's label")
    paired.add_argument("--metric", default="success", help="a metric column of metrics.csv (default: success)")
    paired.add_argument("--reps", type=int, default=2000, help="bootstrap resamples (default: %(default)s)")
    paired.set_defaults(handler=_paired)

    physics = commands.add_parser(
        "physics-check",
        help="measure the arm envs' physics against the design (the numbers of docs/physics.md; minutes)",
        description="Print, for the arm envs (Panda): the steady deflection under a constant push against F/K* and "
        "the fitted ringing frequency and damping ratio against the design (Reach-v0); MuJoCo's fluid forces "
        "with robosuite's air and as built, and the tau_cmd difference of the mujoco and pinocchio model sources; "
        "the translational M* in force in contact at both ends of the inertia action (Wipe-v0, PegInHole-v0).",
    )
    physics.set_defaults(handler=_physics_check)

    noise = commands.add_parser(
        "noise-probe",
        help="how much exploration noise a fragile task survives: noise on a residual agent's zero action",
        description="Play the residual agent's all-zero action (the scripted baseline at the env's fixed gains) "
        "plus Gaussian noise of standard deviation --std (unit action coordinates) on the trajectory slice, the "
        "gains slices or all, and count the episodes that break the part and those that succeed, one table row "
        "per (residual scale, std, target). Episode i is reset with seed --seed + i and draws its noise from "
        "numpy.random.default_rng(seed + i).",
    )
    noise.add_argument("--env", required=True, metavar="ID")
    noise.add_argument("--gains", default="variable_kd", help="gains mode (default: %(default)s)")
    noise.add_argument(
        "--env-kwargs", nargs="+", type=key_value, default=[], metavar="KEY=VALUE", help="gym.make keyword "
        "arguments, values read as YAML",
    )  # fmt: skip
    noise.add_argument("--residual-scale", type=float, nargs="+", default=[0.2], help="(default: %(default)s)")
    noise.add_argument("--std", type=float, nargs="+", default=[0.22, 0.05], help="(default: %(default)s)")
    noise.add_argument("--on", nargs="+", choices=NOISE_TARGETS, default=["all"], help="(default: %(default)s)")
    noise.add_argument("--episodes", type=int, default=30, help="episodes per cell (default: %(default)s)")
    noise.add_argument("--seed", type=int, default=5000, help="seed of episode 0 (default: %(default)s)")
    noise.set_defaults(handler=_noise_probe)

    curves = commands.add_parser(
        "curves",
        help="a learning curve against training wall-clock (or --plot several)",
        description="Train one configuration for --seconds of wall-clock and evaluate the deterministic policy on "
        "the same --episodes episodes every --every seconds (evaluation time not counted), writing the curve to "
        "--out as JSON; or, with --plot A.json B.json ..., draw those curves on one figure (--png).",
    )
    curves.add_argument("--env", metavar="ID")
    curves.add_argument("--algo", default=None, help="default: the env's default algorithm")
    curves.add_argument("--gains", default="variable_kd", help="(default: %(default)s)")
    curves.add_argument("--seed", type=int, default=0)
    curves.add_argument("--seconds", type=float, default=600.0, help="training wall-clock (default: %(default)s)")
    curves.add_argument("--every", type=float, default=60.0, help="seconds between evaluations (default: %(default)s)")
    curves.add_argument("--episodes", type=int, default=10, help="episodes per evaluation (default: %(default)s)")
    curves.add_argument("--hyperparams", default="{}", help="JSON dict of overrides")
    curves.add_argument("--n-envs", type=int, default=None)
    curves.add_argument("--vec-env", default=None)
    curves.add_argument("--label", default=None)
    curves.add_argument("--out", type=Path, help="the curve's JSON file")
    curves.add_argument("--plot", nargs="+", type=Path, help="curve JSON files to draw instead of training")
    curves.add_argument("--png", type=Path, help="--plot: the figure")
    curves.add_argument("--title", default="")
    curves.set_defaults(handler=_curves)

    limits = commands.add_parser(
        "gain-limits",
        help="per-robot gain limits and the inertia floor they meet (the tables of docs/stability.md)",
        description="For each robosuite arm that loads: the eigenvalue range of its own inertia at --env's start "
        "pose over --seeds resets, the coupling that sets where the inertia floor raises a relative M*, and the "
        "part of the default ratio bounds the floor leaves the inertia action; with the default bounds and rate "
        "limits.",
    )
    limits.add_argument("--robots", nargs="+", default=list(GAIN_LIMIT_ROBOTS), help="(default: %(default)s)")
    limits.add_argument("--env", default="impedance_gym/Reach-v0", help="env whose start pose is measured")
    limits.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="(default: %(default)s)")
    limits.set_defaults(handler=_gain_limits)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="impedance-gym", description="Learning-based impedance control on robosuite arms."
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    demo = commands.add_parser(
        "demo",
        help="the best shipped learned-gain agent against fixed gains; writes the report",
        description="The main job, on --env (default UnitMass-v0, the task with current agents): the shipped "
        "learned-gain agent and the "
        "shipped fixed-gain agent with the best score in training's own evaluation, and the scripted baseline "
        "at --level, over --episodes episodes of each --seeds seed in --workers processes, with progress; "
        "writes report.html (verdict, headline figure, tables), report.md, metrics and plots into --out (see "
        "impedance-gym eval). --step-response instead runs the step-response demonstration of the law (10 N "
        "push, designed against measured response).",
    )
    demo.add_argument("--out", default="runs/demo", help="output directory (default: %(default)s)")
    demo.add_argument("--env", default=DEMO_ENV, metavar="ID", help="task (default: %(default)s)")
    demo.add_argument(
        "--episodes", type=int, default=DEMO_EPISODES, help="episodes per seed and configuration (default: %(default)s)"
    )
    demo.add_argument("--seeds", type=int, nargs="+", default=[0], help="evaluation seeds (default: %(default)s)")
    demo.add_argument(
        "--level", default="medium", help="fixed K* level of the scripted baseline (default: %(default)s)"
    )
    _add_run_arguments(demo)
    demo.add_argument("--step-response", action="store_true", help="run the step-response demonstration instead")
    demo.add_argument("--seconds", type=float, default=3.0, help="step response: length of each response, s")
    demo.add_argument(
        "--inertia",
        type=float,
        nargs="+",
        default=[2.0, 30.0],
        metavar="KG",
        help="step response: target translational inertias M* run with F/T feedback (default: %(default)s); "
        "the first is also run without feedback",
    )
    demo.set_defaults(handler=_demo)

    compile_ = commands.add_parser(
        "compile",
        help="compile the numba kernels into their on-disk cache (make venv runs it; else the first env step of a "
        "fresh checkout pays about 40 s)",
    )
    compile_.set_defaults(handler=_compile)

    bench = commands.add_parser("bench", help="benchmarks (every part when no part is named)")
    bench.add_argument(
        "--controller",
        action="store_true",
        help="cost of one evaluation of the law (one physics step) beside one raw mj_step",
    )
    bench.add_argument(
        "--envs",
        action="store_true",
        help="environment steps/s of every id (mujoco and pinocchio models) beside robosuite's stock OSC env",
    )
    bench.add_argument(
        "--train",
        action="store_true",
        help="training steps/s of each contact task's default configuration beside one env process, same run",
    )
    bench.add_argument(
        "--vector",
        action="store_true",
        help="UnitMass-v0 steps per CPU-second: one env beside its batched VectorEnv (--num-envs bodies)",
    )
    bench.add_argument(
        "--learner",
        action="store_true",
        help="gradient updates/s of candidate off-policy learners (SB3, sb3-contrib, sbx) beside each arm task's "
        "env steps/s, same run; run only when named",
    )
    bench.add_argument(
        "--profile",
        action="store_true",
        help="instead: where a policy step's CPU goes (physics, the law, robosuite, the env's parts), per id "
        "(default: PegInHole-v1, Wipe-v0, Door-v0; --steps, default 300)",
    )
    bench.add_argument(
        "--scripted",
        action="store_true",
        help="--profile: step each id under its scripted baseline (its card's policy) instead of random actions; "
        "the policy's own CPU is left out",
    )
    bench.add_argument("--num-envs", type=int, default=256, help="--vector: bodies in the batch (default: %(default)s)")
    bench.add_argument(
        "--train-steps",
        type=int,
        default=3000,
        help="--train: env steps timed per configuration (default: %(default)s)",
    )
    bench.add_argument("--steps", type=int, default=100, help="env steps per timed round (default: %(default)s)")
    bench.add_argument("--rounds", type=int, default=5, help="interleaved rounds; the median is reported")
    bench.add_argument("--ids", nargs="+", metavar="ID", help="only these env ids (default: all registered)")
    bench.add_argument("--repeats", type=int, default=200, help="calls per timed batch (default: %(default)s)")
    bench.add_argument("--batches", type=int, default=20, help="timed batches; the median is reported")
    bench.add_argument(
        "--fuzz",
        type=int,
        metavar="N",
        help="soak instead: N random/extreme-action steps per id in every gains mode and space, with resets; "
        "counts crashes, non-finite observations and sim_unstable episodes (exit 1 on a crash or NaN)",
    )
    bench.add_argument("--chunk", type=int, default=1000, help="fuzz: steps per env build (default: %(default)s)")
    bench.add_argument("--seed", type=int, default=0, help="fuzz: seed (default: %(default)s)")
    bench.add_argument("--progress", action="store_true", help="fuzz: print the running counts after each round")
    bench.set_defaults(handler=_bench)

    from .train.command import DESCRIPTION as TRAIN_DESCRIPTION
    from .train.command import add_train_arguments

    train = commands.add_parser(
        "train",
        help="train an agent (SB3 PPO, SAC or TD3), many seeds and gains modes at once, or export a run",
        description=TRAIN_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_train_arguments(train)
    train.set_defaults(handler=_train)

    evaluation = commands.add_parser(
        "eval",
        help="compare learned gains, fixed gains and scripted baselines on one task; write metrics and a report",
        description=EVAL_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    evaluation.add_argument("--env", required=True, metavar="ID", help="env id, e.g. impedance_gym/UnitMass-v0")
    evaluation.add_argument(
        "--agents", nargs="+", default=[], metavar="NAME_OR_DIR", help="trained agents: shipped names or run folders"
    )
    evaluation.add_argument("--baseline", action="store_true", help="add the task's scripted fixed-gain baseline")
    evaluation.add_argument(
        "--oracle",
        nargs="+",
        default=[],
        metavar="RUN_DIR",
        help="add an 'impedance-gym oracle' run's best fixed gains and best schedule (on the scripted trajectory)",
    )
    evaluation.add_argument(
        "--fixed-gains",
        nargs="*",
        default=["low", "medium", "high"],
        metavar="LEVEL",
        help="fixed K* levels: low, medium, high or numbers in N/m (default: %(default)s; none: no fixed levels)",
    )
    evaluation.add_argument("--episodes", type=int, default=50, help="episodes per seed (default: %(default)s)")
    evaluation.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="evaluation seeds")
    evaluation.add_argument(
        "--grid",
        type=float,
        nargs="+",
        default=[],
        metavar="K",
        help="K* values (N/m) searched on held-out seeds for the best fixed stiffness of each gain-learning agent "
        "and of the baseline; the winner is evaluated as '<label> K=<K> (best fixed)' (default: no search)",
    )
    evaluation.add_argument(
        "--grid-seeds", type=int, nargs="+", default=[100], help="held-out seeds of the grid search (default: 100)"
    )
    evaluation.add_argument("--grid-episodes", type=int, default=10, help="grid-search episodes per seed")
    evaluation.add_argument("--grid-metric", default="return", help="metric the grid search maximises or minimises")
    evaluation.add_argument("--reps", type=int, default=2000, help="bootstrap resamples (default: %(default)s)")
    _add_robustness_arguments(evaluation)
    _add_guard_argument(evaluation)
    evaluation.add_argument("--out", default="runs/eval", help="run directory (default: %(default)s)")
    _add_run_arguments(evaluation)
    evaluation.set_defaults(handler=_eval)

    oracle = commands.add_parser(
        "oracle",
        help="best fixed gains against hand-written and CMA-ES gain schedules on a task's scripted trajectory",
        description=ORACLE_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    oracle.add_argument("--env", required=True, metavar="ID", help="contact task, e.g. impedance_gym/UnitMass-v0")
    oracle.add_argument("--gains", default="variable_kd", help="variable gains mode (default: %(default)s)")
    oracle.add_argument("--episodes", type=int, default=50, help="evaluation episodes per configuration")
    oracle.add_argument("--select-episodes", type=int, default=20, help="selection episodes per candidate")
    oracle.add_argument("--search-episodes", type=int, default=10, help="search episodes per CMA-ES trial")
    oracle.add_argument("--budget", type=int, default=30000, help="CMA-ES search budget, env steps")
    oracle.add_argument("--top-k", type=int, default=3, help="CMA-ES trials re-run on the selection episodes")
    oracle.add_argument("--seeds", type=int, nargs=3, default=[0, 1, 2], metavar=("EVAL", "SELECT", "SEARCH"))
    oracle.add_argument(
        "--objective",
        nargs="+",
        default=None,
        metavar="METRIC",
        help="selection metrics, compared in order, then the return (default: success), e.g. success peak_force",
    )
    oracle.add_argument(
        "--search-metric",
        default="return",
        metavar="METRIC",
        help="what CMA-ES maximises per trial: return, or a metric in its better direction (default: %(default)s)",
    )
    oracle.add_argument(
        "--grid-K",
        nargs="+",
        default=[],
        metavar="GROUP=V1,V2",
        help="fixed-grid K* values of an axis group (axis; or lateral, vertical, rotation), in place of the default",
    )
    oracle.add_argument(
        "--grid-zeta", type=float, nargs="+", default=None, metavar="ZETA", help="fixed-grid zeta values"
    )
    oracle.add_argument(
        "--grid-M", nargs="+", default=[], metavar="GROUP=V1,V2", help="fixed-grid M* values (variable_full)"
    )
    oracle.add_argument(
        "--env-kwarg",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="a further gym.make keyword argument for every configuration (VALUE read as YAML)",
    )
    oracle.add_argument("--sampler-seed", type=int, default=0, help="CMA-ES sampler seed")
    oracle.add_argument("--popsize", type=int, default=None, help="CMA-ES population (default: 4 + 3 ln n)")
    oracle.add_argument("--reps", type=int, default=2000, help="bootstrap resamples (default: %(default)s)")
    oracle.add_argument(
        "--no-force-aware",
        dest="force_aware",
        action="store_false",
        help="skip the force-aware trajectory lines (run by default when the task's card names a family)",
    )
    oracle.add_argument("--smoke", action="store_true", help="a tiny setting for a first look (not for figures)")
    oracle.add_argument("--out", default="runs/oracle", help="run directory (default: %(default)s)")
    oracle.set_defaults(handler=_oracle)
    _add_tool_commands(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
