"""FeederInsert-v0's gap, measured before the oracle's force-aware line lands (issue 27): not a test, a script.

Both sides get the same force-aware trajectory family (:class:`~impedance_gym.policies.scripted.FeederGuardedInsert`)
and the same vertical and rotational gains; they differ only in the lateral gains:

1. selection (seeds ``--select-seed`` + i): every fixed lateral (K*, zeta, M*) of the grid with the default
   trajectory; the ``--top`` best then each with every trajectory variant of :data:`TRAJECTORIES`; the hand schedule
   with every variant too. Each side keeps its best (success, then mean lateral force).
2. evaluation (seeds ``--eval-seed`` + i, disjoint): the best fixed and the hand schedule, ``--episodes`` each, the
   same seeds (paired). Wilson 95 % intervals, the paired difference with a percentile bootstrap 95 % interval.

Run from the worktree's parent with the package first on the path::

    PYTHONPATH=/work/wt/feeder python impedance_gym/tests/feeder_gap.py --out runs/feeder_gap.json

Prints a markdown table and writes every episode to ``--out``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from helpers import wilson  # tests/helpers.py: this script's folder is first on sys.path

import impedance_gym  # noqa: F401  (registers the ids)
from impedance_gym.eval.stats.statistics import bootstrap_mean_ci
from impedance_gym.policies import PhaseSchedule, ScheduledPolicy, hand_schedule
from impedance_gym.policies.schedules import PhaseGains, ScheduleParams

ENV_ID = "impedance_gym/FeederInsert-v0"
VERTICAL = {"K": 5000.0, "damping_ratio": 1.0, "M": 1.0}
ROTATION = {"K": 50.0, "damping_ratio": 1.0, "M": 1.0}
GRID = {"K": (500.0, 5000.0), "damping_ratio": (0.5, 1.0, 2.0), "M": (0.75, 1.2, 2.0, 4.0)}
"""Lateral fixed gains searched: K* N/m, zeta, M* as a multiple of diag Lambda (24 points)."""
TRAJECTORIES: tuple[Mapping[str, float], ...] = (
    {},
    {"approach_rate": 0.002, "contact_rate": 0.0005, "slow_height": 0.004},
    {"force_setpoint": 40.0, "press_rate": 0.003},
)
"""The trajectory variants each side's finalists try (the default first)."""


def constant(lateral: Mapping[str, float]) -> ScheduleParams:
    """Fixed gains as a schedule whose two phases are equal."""
    gains = PhaseGains(
        K={"lateral": lateral["K"], "vertical": VERTICAL["K"], "rotation": ROTATION["K"]},
        damping_ratio={"lateral": lateral["damping_ratio"], "vertical": VERTICAL["damping_ratio"],
                       "rotation": ROTATION["damping_ratio"]},
        M={"lateral": lateral["M"], "vertical": VERTICAL["M"], "rotation": ROTATION["M"]},
    )  # fmt: skip
    return ScheduleParams(free=gains, contact=gains, contact_threshold=1.0)


def run(env: gym.Env, params: ScheduleParams, trajectory: Mapping[str, float], seeds: range) -> list[dict[str, Any]]:
    """One episode per seed with the force-aware trajectory and the schedule; per-episode outcomes."""
    policy = ScheduledPolicy(env, PhaseSchedule(env, params), baseline_kwargs=dict(trajectory))
    out = []
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        policy.reset()
        done = False
        while not done:
            action, _ = policy.predict(obs)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        out.append({
            "seed": seed, "success": bool(info["is_success"]), "tracking_violated": bool(info["tracking_violated"]),
            "jammed": bool(info["jammed"]), "depth": float(info["insertion_depth"]),
            "tracking_error_max": float(info["tracking_error_max"]),
            "lateral_force_max": float(info["lateral_force_max"]),
        })  # fmt: skip
    return out


def score(records: list[dict[str, Any]]) -> tuple[float, float]:
    """Selection key: success rate, then the lower mean lateral force."""
    return float(np.mean([r["success"] for r in records])), -float(np.mean([r["lateral_force_max"] for r in records]))


def summary(records: list[dict[str, Any]]) -> dict[str, Any]:
    n = len(records)
    k = sum(r["success"] for r in records)
    low, high = wilson(k, n)
    return {
        "success": k / n, "wilson": [low, high], "n": n,
        "tracking_violated": float(np.mean([r["tracking_violated"] for r in records])),
        "jammed": float(np.mean([r["jammed"] for r in records])),
        "median_lateral_force_max": float(np.median([r["lateral_force_max"] for r in records])),
        "median_tracking_error_max_um": 1e6 * float(np.median([r["tracking_error_max"] for r in records])),
    }  # fmt: skip


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--select-episodes", type=int, default=10)
    parser.add_argument("--select-seed", type=int, default=20000)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--eval-seed", type=int, default=90000)
    parser.add_argument("--top", type=int, default=4)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    start = time.time()
    env = gym.make(ENV_ID)
    select = range(args.select_seed, args.select_seed + args.select_episodes)
    grid = [dict(zip(GRID, values, strict=True)) for values in itertools.product(*GRID.values())]
    rows = []
    for lateral in grid:
        records = run(env, constant(lateral), TRAJECTORIES[0], select)
        rows.append({"lateral": lateral, "trajectory": TRAJECTORIES[0], "score": score(records), **summary(records)})
        print(f"fixed {lateral} traj 0: {rows[-1]['score']}", flush=True)
    finalists = sorted(rows, key=lambda row: row["score"], reverse=True)[: args.top]
    for row in finalists:
        for trajectory in TRAJECTORIES[1:]:
            records = run(env, constant(row["lateral"]), trajectory, select)
            rows.append(
                {"lateral": row["lateral"], "trajectory": trajectory, "score": score(records), **summary(records)}
            )
            print(f"fixed {row['lateral']} traj {trajectory}: {rows[-1]['score']}", flush=True)
    best_fixed = max(rows, key=lambda row: row["score"])
    hand = hand_schedule(env)
    hand_rows = []
    for trajectory in TRAJECTORIES:
        records = run(env, hand, trajectory, select)
        hand_rows.append({"trajectory": trajectory, "score": score(records), **summary(records)})
        print(f"hand traj {trajectory}: {hand_rows[-1]['score']}", flush=True)
    best_hand = max(hand_rows, key=lambda row: row["score"])
    evaluation = range(args.eval_seed, args.eval_seed + args.episodes)
    fixed_records = run(env, constant(best_fixed["lateral"]), best_fixed["trajectory"], evaluation)
    hand_records = run(env, hand, best_hand["trajectory"], evaluation)
    successes = {side: np.array([r["success"] for r in records], float)
                 for side, records in (("fixed", fixed_records), ("hand", hand_records))}  # fmt: skip
    diff = successes["hand"] - successes["fixed"]
    mean, low, high, n = bootstrap_mean_ci(diff)
    fixed_summary, hand_summary = summary(fixed_records), summary(hand_records)
    result = {
        "grid": rows, "hand_selection": hand_rows,
        "best_fixed": {"lateral": best_fixed["lateral"], "trajectory": best_fixed["trajectory"], **fixed_summary},
        "hand": {"trajectory": best_hand["trajectory"], **hand_summary},
        "paired_difference": {"mean": mean, "ci": [low, high], "n": n},
        "relative": (hand_summary["success"] - fixed_summary["success"]) / max(fixed_summary["success"], 1e-9),
        "seconds": time.time() - start, "select_seeds": [select.start, select.stop],
        "eval_seeds": [evaluation.start, evaluation.stop],
        "episodes": {"fixed": fixed_records, "hand": hand_records},
    }  # fmt: skip
    print("\n| configuration | success (95 % Wilson) | tracking violated | jammed | median largest step-mean lateral "
          "force (N) |")  # fmt: skip
    print("|---|---|---:|---:|---:|")
    sides = (("best fixed " + json.dumps(best_fixed["lateral"]), fixed_summary), ("hand schedule", hand_summary))
    for name, s in sides:
        print(
            f"| {name} | {s['success']:.2f} [{s['wilson'][0]:.2f}, {s['wilson'][1]:.2f}] "
            f"| {s['tracking_violated']:.2f} | {s['jammed']:.2f} | {s['median_lateral_force_max']:.1f} |"
        )
    print(f"| hand - best fixed (paired, bootstrap 95 %) | {mean:+.2f} [{low:+.2f}, {high:+.2f}], "
          f"relative {result['relative']:+.0%} | | | |")  # fmt: skip
    print(f"trajectories: fixed {best_fixed['trajectory']}, hand {best_hand['trajectory']}; {result['seconds']:.0f} s")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
