"""The ``impedance-gym`` command line.

Each subcommand imports the module that implements it only when it runs, so
``impedance-gym --help`` stays fast and does not load robosuite or torch.
"""

from __future__ import annotations

import argparse
import sys


def _demo(args: argparse.Namespace) -> int:
    if args.step_response:
        from .eval.step_response_demo import run_demo as run_step_response

        run_step_response(out_dir=args.out, seconds=args.seconds, inertias=tuple(args.inertia))
        return 0
    from .eval.demo import NoShippedAgentError, run_demo

    if args.episodes < 1:
        print("impedance-gym demo: --episodes must be at least 1", file=sys.stderr)
        return 2
    import torch

    torch.set_num_threads(1)  # one policy evaluation at a time: torch's thread pool only contends with the envs
    try:
        results = run_demo(env_id=args.env, episodes=args.episodes, seeds=tuple(args.seeds), out=args.out)
    except NoShippedAgentError as error:
        print(f"impedance-gym demo: {error}", file=sys.stderr)
        return 2
    for verdict in results["verdicts"]:
        print("-", verdict["sentence"].replace("**", ""))
    print(f"report: {args.out}/report.md, {args.out}/report.html")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from .bench import run_controller_bench, run_env_bench, run_train_bench, run_vector_bench

    everything = not (args.controller or args.envs or args.train or args.vector)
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
    from .eval.guard import guard_problem

    return guard_problem(args.env)


def _add_guard_argument(evaluation: argparse.ArgumentParser) -> None:
    evaluation.add_argument(
        "--guard",
        action="store_true",
        help="also run every configuration with the passivity guard (passivity='tank', '<label> +tank') and "
        "compare success, peak force and energy guard on against off",
    )


def _eval(args: argparse.Namespace) -> int:
    from .eval.report import run_eval

    if not args.agents and not args.baseline:
        print("impedance-gym eval: give --agents and/or --baseline", file=sys.stderr)
        return 2
    problem = _sweep_problem(args) or _guard_problem(args)
    if problem:
        print(f"impedance-gym eval: {problem}", file=sys.stderr)
        return 2
    if args.agents:  # one policy evaluation at a time: torch's thread pool only contends with the envs
        import torch

        torch.set_num_threads(1)
    results = run_eval(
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
    )
    for verdict in results["verdicts"]:
        print("-", verdict["sentence"].replace("**", ""))
    for sentence in results.get("robustness", {}).get("verdicts", []):
        print("- robustness:", sentence.replace("**", ""))
    if "guard" in results:
        print("- passivity guard:", results["guard"]["summary"])
    print(f"report: {args.out}/report.md, {args.out}/report.html")
    return 0


EVAL_DESCRIPTION = """\
Evaluate configurations on one task over the same episodes and write a run directory (metrics.csv,
summary.csv, results.json, bars.png, profiles.png, stiffness_vs_contact.png, report.md, report.html).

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

Statistics: mean with a 95 % bootstrap CI per metric (n beside it), rliable IQM and probability of
improvement of the first learned-gain agent; a metric is won significantly when the winner's CI overlaps
no other. Episode i of seed s is reset with seed 1000*s + i.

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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="impedance-gym", description="Learning-based impedance control on robosuite arms."
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    demo = commands.add_parser(
        "demo",
        help="evaluate the shipped PegInHole agents against fixed gains and write the report",
        description="The main job: every shipped agent trained on --env (default PegInHole-v0), each "
        "gain-learning one also with K* held at the low, medium and high fixed stiffness, and the scripted "
        "baseline at those levels, over --episodes episodes of each --seeds seed; writes report.md, "
        "report.html, metrics and plots into --out (see impedance-gym eval). --step-response instead runs "
        "the step-response demonstration of the law (10 N push, designed against measured response).",
    )
    demo.add_argument("--out", default="runs/demo", help="output directory (default: %(default)s)")
    demo.add_argument("--env", default="impedance_gym/PegInHole-v0", metavar="ID", help="task (default: %(default)s)")
    demo.add_argument("--episodes", type=int, default=4, help="episodes per seed (default: %(default)s)")
    demo.add_argument("--seeds", type=int, nargs="+", default=[0], help="evaluation seeds (default: %(default)s)")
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
    evaluation.set_defaults(handler=_eval)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
