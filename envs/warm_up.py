"""Fill numba's on-disk cache of the compiled kernels (``impedance-gym compile``; ``make venv`` runs it).

The compiled physics step (:mod:`~impedance_gym.envs.law_kernel`) and Wipe's marker kernel
(:mod:`~impedance_gym.envs.scenes.wipe_markers`) are ``numba.njit(cache=True)``: the first process that steps
an env compiles them (about 40 CPU-s on 2 cores) and writes the result beside the sources, where every later
process loads it. Stepping each robosuite task once, in each model source, feedback and space the kernels
specialise on, compiles every variant up front instead of in the first test or the first training run.
"""

from __future__ import annotations

import time
from typing import Any

VARIANTS: tuple[dict[str, Any], ...] = (
    {},
    {"model": "pinocchio"},
    {"ext_force_source": "ideal"},
    {"ext_force_source": "none"},
    {"space": "joint"},
)
"""Keyword arguments whose combinations the kernels specialise on (each stepped on every robosuite task)."""


def warm_up(steps: int = 2) -> float:
    """Step every robosuite task's env ``steps`` times in each of :data:`VARIANTS`; the wall time it took, s."""
    import gymnasium as gym
    import numpy as np
    from gymnasium.envs.registration import load_env_creator

    from . import register_envs, task_cards

    register_envs()
    started = time.perf_counter()
    rng = np.random.default_rng(0)
    for card in task_cards():
        if card.backend != "robosuite":
            continue
        for kwargs in VARIANTS:
            if kwargs.get("space", "cartesian") not in load_env_creator(card.entry_point).spaces:
                continue  # a Cartesian-only task in joint space: the other tasks compile those kernels
            env = gym.make(card.id, **kwargs)
            env.reset(seed=0)
            for _ in range(steps):
                env.step(rng.uniform(-1.0, 1.0, env.action_space.shape))
            env.close()
    _compile_marker_kernel()  # random steps rarely touch Wipe's table, where robosuite first asks for it
    return time.perf_counter() - started


def _compile_marker_kernel() -> None:
    """Call Wipe's marker kernel once with the argument types its runtime calls have (``install``)."""
    import numpy as np

    from .law_kernel import DDOT, native_functions
    from .scenes.wipe_markers import active_markers

    functions = native_functions()
    if functions is not None:  # without numpy's cblas_ddot the kernel is never installed
        active_markers(int(functions[DDOT]), np.eye(4, 3), np.zeros((1, 3)), np.zeros(1, dtype=np.int64))
