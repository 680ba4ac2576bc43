"""Polish-v0's gap, measured before the oracle's force-aware line lands (issue 27): not a test, a script.

The best fixed gains over a grid of (vertical M* ratio, vertical zeta), the lateral axes heavy and damped as in
the hand schedule, each with a few settings of the force-aware trajectory
(:class:`~impedance_gym.policies.polish.PolishForceAware`), chosen on selection seeds; against the hand
schedule (:func:`~impedance_gym.policies.polish.polish_hand`) with the same trajectory settings chosen the same
way. Both are then run on evaluation seeds disjoint from the selection's; success with 95 % Wilson intervals,
and the paired difference with a percentile bootstrap interval. Run::

    PYTHONPATH=<parent of the package> python tests/polish_gap.py --select 6 --episodes 50 --out runs/polish_gap.json

Everything runs in ``gains="variable_full"`` with the env's defaults; fixed gains are a schedule whose two phases
are equal, so both sides run through the same code path.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time

import gymnasium as gym
import numpy as np
from helpers import wilson  # tests/helpers.py: this script's folder is first on sys.path

import impedance_gym  # noqa: F401  (registers the ids)
from impedance_gym.eval.stats.statistics import bootstrap_mean_ci
from impedance_gym.policies.polish import polish_hand
from impedance_gym.policies.schedules import PhaseGains, PhaseSchedule, ScheduledPolicy, ScheduleParams

SELECT_SEED = 50_000
EVAL_SEED = 60_000
GRID_M = (0.5, 0.75, 1.0, 1.25, 1.5, 2.5)
GRID_ZETA = (1.0, 2.0)
TRAJECTORIES = ({"force_ref": 10.0, "admittance": 0.3}, {"force_ref": 9.0, "admittance": 0.15})


def fixed_params(env: gym.Env, m_vertical: float, zeta_vertical: float) -> ScheduleParams:
    hand = polish_hand(env)
    gains = PhaseGains(
        K=dict(hand.free.K),
        damping_ratio={**dict(hand.free.damping_ratio), "vertical": zeta_vertical},
        M={**dict(hand.free.M), "vertical": m_vertical},
    )
    return ScheduleParams(free=gains, contact=gains, contact_threshold=hand.contact_threshold)


def run(env: gym.Env, params: ScheduleParams, trajectory: dict, seeds: range) -> list[dict]:
    out = []
    for seed in seeds:
        policy = ScheduledPolicy(env, PhaseSchedule(env, params), baseline_kwargs=trajectory)
        obs, info = env.reset(seed=seed)
        policy.reset()
        for _ in range(env.spec.max_episode_steps):
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            if terminated or truncated:
                break
        out.append(
            {
                "seed": seed,
                "success": bool(info["is_success"]),
                "tracking_violated": bool(info["tracking_violated"]),
                "tracking_error_max": float(info["tracking_error_max"]),
                "in_band_fraction": float(info["in_band_fraction"]),
                "wiped_fraction": float(info["wiped_fraction"]),
                "broken": bool(info["broken"]),
                "ripple_median": float(np.median(env.unwrapped.ripples)) if env.unwrapped.ripples else float("nan"),
            }
        )
    return out


def score(records: list[dict]) -> tuple[float, float]:
    """(success rate, mean in-band fraction): the selection's key, success first."""
    return float(np.mean([r["success"] for r in records])), float(np.mean([r["in_band_fraction"] for r in records]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--select", type=int, default=6, help="selection episodes per candidate")
    parser.add_argument("--episodes", type=int, default=50, help="evaluation episodes per side")
    parser.add_argument("--out", default=None)
    parser.add_argument("--also-fixed", default="", help="'M,zeta;M,zeta': further fixed points run on the "
                        "evaluation seeds too (each with its best trajectory on the selection): a conservative check "
                        "that the selection did not miss a better fixed point")  # fmt: skip
    parser.add_argument("--table", action="store_true", help="only the spec's trade-off table: per vertical M* ratio "
                        "(zeta 1, the first trajectory setting), the free-motion vibration and the median contact "
                        "ripple on seeds 300-303, then the hand schedule's")  # fmt: skip
    args = parser.parse_args()
    start = time.time()
    env = gym.make("impedance_gym/Polish-v0", gains="variable_full")
    if args.table:
        rows = [(f"fixed {m}", fixed_params(env, m, 1.0)) for m in GRID_M] + [("hand", polish_hand(env))]
        for name, params in rows:
            records = run(env, params, TRAJECTORIES[0], range(300, 304))
            vibration = [round(r["tracking_error_max"] * 1e6, 1) for r in records]
            ripple = [round(r["ripple_median"], 2) for r in records]
            print(f"{name}: vibration (um) {vibration}, median ripple (N) {ripple}", flush=True)
        return
    select = range(SELECT_SEED, SELECT_SEED + args.select)
    fixed = []
    for m, zeta, trajectory in itertools.product(GRID_M, GRID_ZETA, TRAJECTORIES):
        records = run(env, fixed_params(env, m, zeta), trajectory, select)
        fixed.append(((m, zeta, trajectory), score(records)))
        print(f"fixed M*z {m} zeta {zeta} {trajectory}: success, band {score(records)}", flush=True)
    hand = []
    for trajectory in TRAJECTORIES:
        records = run(env, polish_hand(env), trajectory, select)
        hand.append((trajectory, score(records)))
        print(f"hand {trajectory}: success, band {score(records)}", flush=True)
    (m, zeta, fixed_trajectory), _ = max(fixed, key=lambda item: item[1])
    hand_trajectory, _ = max(hand, key=lambda item: item[1])
    evaluation = range(EVAL_SEED, EVAL_SEED + args.episodes)
    best = run(env, fixed_params(env, m, zeta), fixed_trajectory, evaluation)
    scheduled = run(env, polish_hand(env), hand_trajectory, evaluation)
    a = np.array([r["success"] for r in best], dtype=float)
    b = np.array([r["success"] for r in scheduled], dtype=float)
    # paired percentile bootstrap, 10 000 resamples; seed 0 for every comparison (the same resampled episodes)
    mean, low, high, _ = bootstrap_mean_ci(b - a, reps=10_000)
    result = {
        "best_fixed": {"M_vertical": m, "zeta_vertical": zeta, "trajectory": fixed_trajectory,
                       "success": a.mean(), "wilson": wilson(int(a.sum()), len(a))},
        "hand_schedule": {"trajectory": hand_trajectory, "success": b.mean(), "wilson": wilson(int(b.sum()), len(b))},
        "paired_difference": {"mean": mean, "bootstrap_95": [low, high]},
        "n": len(a),
        "selection": {"fixed": [[list(k[:2]), k[2], s] for k, s in fixed], "hand": [[t, s] for t, s in hand]},
        "episodes": {"best_fixed": best, "hand_schedule": scheduled},
        "wall_clock_s": time.time() - start,
    }  # fmt: skip
    also = {}
    for item in filter(None, args.also_fixed.split(";")):
        point = tuple(float(v) for v in item.split(","))
        (_, _, trajectory), _ = max((c for c in fixed if c[0][:2] == point), key=lambda c: c[1])
        records = run(env, fixed_params(env, *point), trajectory, evaluation)
        x = np.array([r["success"] for r in records], dtype=float)
        minus = list(bootstrap_mean_ci(b - x, reps=10_000)[:3])
        interval = wilson(int(x.sum()), len(x))
        also[item] = {"trajectory": trajectory, "success": x.mean(), "wilson": interval, "hand_minus": minus,
                      "episodes": records}  # fmt: skip
        print(f"fixed {item}: success {x.mean():.2f} {interval}; hand - it {minus}")
    result["also_fixed"] = also
    for side in ("best_fixed", "hand_schedule"):
        r = result[side]
        print(f"{side}: success {r['success']:.2f} [{r['wilson'][0]:.2f}, {r['wilson'][1]:.2f}]")
    d = result["paired_difference"]
    print(f"hand - best fixed: {d['mean']:+.2f} [{d['bootstrap_95'][0]:+.2f}, {d['bootstrap_95'][1]:+.2f}], n {len(a)}")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(result, f, indent=1, default=float)


if __name__ == "__main__":
    main()
