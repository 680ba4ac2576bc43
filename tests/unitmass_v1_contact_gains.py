"""Why an off-policy agent on UnitMass-v1 stays short of the hand schedule (issue 24): its contact gains.

For each agent (a run directory of ``impedance-gym train --algo sbx_sac`` or a shipped agent), on 20 episodes
(reset seeds 30000 + i, its own env and wrappers, deterministic actions):

1. its success and the gains it holds in free motion and in contact (median, and 10-90 % in contact);
2. its success when, from the first touch on, its K* and zeta actions are replaced by a constant pair: its own
   trajectory and free-motion gains kept, so this asks whether constant contact gains exist that it could have
   learned;
3. its success with its gain actions low-passed (:class:`~impedance_gym.policies.gain_smoothing.GainSmoothing`,
   alpha 0.3, added outside its own wrappers);
4. for an sbx run directory: its critic's min-Q at its own contact states (every fifth contact step of five
   episodes), with the K* and zeta actions replaced by each pair, minus Q at its own action: the critic's view
   of a one-step change under the agent's current policy.

    python tests/unitmass_v1_contact_gains.py runs/campaign/unitmass_v1_sbx/variable_kd_seed0 ...
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from impedance_gym.policies import load
from impedance_gym.policies.gain_smoothing import GainSmoothing

SEEDS = range(30000, 30020)
PAIRS = ((300.0, 0.5), (300.0, 1.0), (150.0, 0.5), (700.0, 0.5), (300.0, 1.9), (20.0, 1.9))
"""(K* in N/m, zeta) put in force from the first touch; the first is the hand schedule's contact phase."""


def _episode(agent: Any, env: Any, seed: int, pair: tuple[float, float] | None, sample: list | None) -> tuple:
    layout = env.unwrapped.layout
    obs, _ = env.reset(seed=seed)
    touched, done, step, free, contact = False, False, 0, [], []
    info: dict[str, Any] = {}
    while not done:
        action, _ = agent.predict(obs, deterministic=True)
        action = np.array(action, dtype=np.float32)
        if touched and pair is not None:
            action[layout.slices["stiffness"]] = layout.bounds.to_unit("K", np.array([pair[0]]))
            action[layout.slices["damping_ratio"]] = layout.bounds.to_unit("damping_ratio", np.array([pair[1]]))
        if touched and sample is not None and step % 5 == 0:
            sample.append((agent.normalize_obs(obs), action))
        obs, _, terminated, truncated, info = env.step(action)
        gains = env.unwrapped.gains_in_force()
        (contact if touched else free).append((float(gains["K"][0]), float(gains["damping_ratio"][0])))
        touched, done, step = touched or bool(info["touched"]), terminated or truncated, step + 1
    return bool(info["is_success"]), free, contact


def _critic_table(agent: Any, sample: list) -> str:
    import jax.numpy as jnp

    layout = agent.make_env().unwrapped.layout
    states = jnp.asarray(np.array([s for s, _ in sample]))
    actions = np.array([a for _, a in sample])
    critic = agent.model.policy.qf_state

    def q(a: np.ndarray) -> np.ndarray:
        return np.asarray(critic.apply_fn(critic.params, states, jnp.asarray(a))).min(axis=0).ravel()

    own = q(actions)
    cells = []
    for k, zeta in PAIRS:
        changed = actions.copy()
        changed[:, layout.slices["stiffness"]] = layout.bounds.to_unit("K", np.array([k]))
        changed[:, layout.slices["damping_ratio"]] = layout.bounds.to_unit("damping_ratio", np.array([zeta]))
        cells.append(f"{(q(changed) - own).mean():+.2f}")
    return f"Q(own) {own.mean():.1f}; Q(pair) - Q(own): " + " | ".join(cells)


def main(paths: list[str]) -> None:
    print("| agent | success | free K*, zeta | contact K* (10-90 %), zeta (10-90 %) | "
          + " | ".join(f"contact {k:g}, {z:g}" for k, z in PAIRS) + " | gain actions smoothed (0.3) |")  # fmt: skip
    for path in paths:
        agent = load(path, snapshot="best")
        env = agent.make_env()
        sample: list = []
        own = [_episode(agent, env, seed, None, sample if i < 5 else None) for i, seed in enumerate(SEEDS)]
        free = np.array([g for _, f, _ in own for g in f])
        contact = np.array([g for _, _, c in own for g in c])
        k10, k50, k90 = np.percentile(contact[:, 0], (10, 50, 90))
        z10, z50, z90 = np.percentile(contact[:, 1], (10, 50, 90))
        overridden = [np.mean([_episode(agent, env, s, pair, None)[0] for s in SEEDS]) for pair in PAIRS]
        smoothed = np.mean([_episode(agent, GainSmoothing(env, 0.3), s, None, None)[0] for s in SEEDS])
        print(f"| {path} | {np.mean([o[0] for o in own]):.2f} | {np.median(free[:, 0]):.0f}, "
              f"{np.median(free[:, 1]):.2f} | {k50:.0f} ({k10:.0f}-{k90:.0f}), {z50:.2f} ({z10:.2f}-{z90:.2f}) | "
              + " | ".join(f"{s:.2f}" for s in overridden) + f" | {smoothed:.2f} |")  # fmt: skip
        if hasattr(agent.model.policy, "qf_state"):
            print(f"|  critic | {_critic_table(agent, sample)} |")


if __name__ == "__main__":
    main(sys.argv[1:])
