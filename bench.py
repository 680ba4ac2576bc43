"""Micro-benchmarks behind ``impedance-gym bench``.

``--controller``: the cost of one evaluation of the law, i.e. one
:meth:`~impedance_gym.envs.impedance_arm.ImpedanceArm.compute_torque` call,
which runs once per physics step. It is measured on a live robosuite Panda
(Lift, F/T feedback) held at a fixed state, for each space and model source,
beside one raw ``mujoco.mj_step`` of the same compiled model.

``--envs``: environment steps per second of each env (Cartesian ``variable_kd`` law, mujoco and
pinocchio models) beside a raw ``mj_step`` loop of its own scene and, for the tasks robosuite has,
robosuite's stock OSC env; the ratios to the stock env, and each env's share of the raw loop's rate
(the rest of its CPU time is the law, robosuite's per-policy-step bookkeeping and the env's own step).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence

import numpy as np

SPACES = ("joint", "cartesian")
MODELS = ("mujoco", "pinocchio")


@dataclasses.dataclass(frozen=True)
class Timing:
    """Median CPU cost of one call, µs, over ``batches`` timed batches of ``repeats`` calls each."""

    median_us: float
    batches: int
    repeats: int


def _is_unit_mass(env_id: str) -> bool:
    """A numpy task (UnitMass-v0 and -v1: one body, no robosuite, no ``model`` or ``space`` argument), by its card."""
    from .envs import task_card

    return task_card(env_id).backend == "numpy"


def stock_tasks() -> dict[str, str]:
    """Env id -> the stock robosuite env ``--envs`` compares it with, from the task cards."""
    from .envs import task_cards

    return {card.id: card.stock_robosuite_env for card in task_cards() if card.stock_robosuite_env}


def contact_tasks() -> tuple[str, ...]:
    """The robosuite contact tasks whose default training configuration ``--train`` measures (``bench_train`` on
    their cards)."""
    from .envs import task_cards

    return tuple(card.id for card in task_cards() if card.bench_train)


def time_call(call: Callable[[], object], repeats: int, batches: int, before_batch: Callable[[], object]) -> Timing:
    """CPU time per call of ``call`` (``time.process_time_ns``, steadier than wall time on a loaded machine).

    One untimed warm-up batch, then the median of ``batches``.
    """
    per_call = []
    for batch in range(batches + 1):
        before_batch()
        start = time.process_time_ns()
        for _ in range(repeats):
            call()
        elapsed = time.process_time_ns() - start
        if batch:  # batch 0 warms caches, lazily built buffers and pinocchio's first pass
            per_call.append(elapsed / repeats / 1e3)
    return Timing(float(np.median(per_call)), batches, repeats)


def controller_timings(repeats: int = 200, batches: int = 20) -> tuple[dict[tuple[str, str], Timing], Timing]:
    """Law cost per (space, model) and the cost of one ``mj_step``, on a Panda in robosuite's Lift."""
    import mujoco

    from .envs.blas import single_threaded_blas
    from .envs.impedance_arm import ArmControlConfig
    from .envs.robosuite_adapter import make_impedance_arm, make_robosuite_env

    env = make_robosuite_env("Lift", initialization_noise=None)
    env.reset()
    model, data = env.sim.model._model, env.sim.data._data
    mujoco.mj_forward(model, data)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    fixed_state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, fixed_state, spec)

    law: dict[tuple[str, str], Timing] = {}
    hold_torque = None
    for space in SPACES:
        for source in MODELS:
            mujoco.mj_setState(model, data, fixed_state, spec)
            arm = make_impedance_arm(env, ArmControlConfig(space=space, model=source, ext_force_source="ft_sensor"))
            # compute_torque only reads the data, so the state stays fixed; reset() rewinds the substep counter.
            with single_threaded_blas():  # as the environments step (envs/blas.py)
                law[space, source] = time_call(arm.compute_torque, repeats, batches, arm.reset)
            if space == "cartesian" and source == "mujoco":
                hold_torque = arm.compute_torque().copy()

    # Raw physics on a copy of the same model and state, holding the pose with the law's torque;
    # the state is rewound before each batch so every batch steps the same 2·repeats ms of motion.
    physics = mujoco.MjData(model)
    physics_ctrl = data.ctrl.copy()
    physics_ctrl[arm.actuator_ids] = hold_torque

    def rewind() -> None:
        mujoco.mj_setState(model, physics, fixed_state, spec)
        physics.ctrl[:] = physics_ctrl
        mujoco.mj_forward(model, physics)

    step = time_call(lambda: mujoco.mj_step(model, physics), repeats, batches, rewind)
    env.close()
    return law, step


def format_controller_table(law: dict[tuple[str, str], Timing], step: Timing) -> str:
    """The table printed by ``impedance-gym bench --controller``."""
    lines = [
        "| space     | model     | law / step (µs) | mj_step (µs) | law / mj_step |",
        "|-----------|-----------|----------------:|-------------:|--------------:|",
    ]
    for (space, source), timing in law.items():
        ratio = timing.median_us / step.median_us
        lines.append(
            f"| {space:<9} | {source:<9} | {timing.median_us:>15.1f} | {step.median_us:>12.1f} | {ratio:>13.2f} |"
        )
    return "\n".join(lines)


def run_controller_bench(repeats: int = 200, batches: int = 20) -> str:
    """Measure, print and return the controller table."""
    law, step = controller_timings(repeats, batches)
    table = format_controller_table(law, step)
    print(
        f"CPU cost of the law per physics step (Panda, robosuite Lift, F/T feedback, fixed state, one BLAS thread); "
        f"median of {batches} batches x {repeats} calls, after one warm-up batch."
    )
    print(table)
    return table


# -- environment throughput (``--envs``) ---------------------------------------------------------

"""Our ids whose robosuite task exists stock, for the comparison."""
STOCK_KWARGS = {"Door": {"use_latch": False}}
"""Make the stock task match ours (Door-v0 has no latch by default, as in robosuite's benchmark)."""


def _stock_env(task: str, control_freq: float = 20.0):
    """robosuite's own env for ``task``: OSC_POSE with variable impedance, soft resets, no cameras."""
    import robosuite
    from robosuite.controllers import load_composite_controller_config

    config = load_composite_controller_config(robot="Panda")
    config["body_parts"]["right"]["impedance_mode"] = "variable"
    return robosuite.make(
        task, robots="Panda", controller_configs=config, has_renderer=False, has_offscreen_renderer=False,
        use_camera_obs=False, hard_reset=False, control_freq=control_freq, ignore_done=True, reward_shaping=True,
        **STOCK_KWARGS.get(task, {}),
    )  # fmt: skip


def _stepper(env, rng: np.random.Generator, low: np.ndarray, high: np.ndarray) -> Callable[[], object]:
    def step() -> object:
        return env.step(rng.uniform(low, high))

    return step


REPLAY_SEED = 1
"""The random actions of ``bench --envs``' rows of our envs, and of the trajectory their raw loop replays."""


def _seeded_stepper(env, actions: list[np.random.Generator]) -> Callable[[], object]:
    low, high = env.action_space.low, env.action_space.high

    def step() -> object:
        return env.step(actions[0].uniform(low, high))

    return step


def _seeded_reset(env, actions: list[np.random.Generator]) -> None:
    env.reset(seed=0)
    actions[0] = np.random.default_rng(REPLAY_SEED)


def _raw_name(scene: str) -> str:
    return f"raw mj_step loop ({scene} scene, per policy step)"


def _raw_policy_step(env) -> Callable[[], None]:
    """``mj_step`` of a robosuite env's own model and data, as many as one policy step has (25 at 20 Hz)."""
    import mujoco

    model, data = env.sim.model._model, env.sim.data._data
    substeps = round(env.control_timestep / env.model_timestep)

    def raw_policy_step() -> None:
        for _ in range(substeps):
            mujoco.mj_step(model, data)

    return raw_policy_step


def _raw_scene(env, steps: int, seed: int = 0) -> tuple[Callable[[], None], Callable[[], None]]:
    """(step, reset) of a raw ``mj_step`` loop that replays ``steps`` policy steps of one of our envs: the physics
    alone of the same scene along the same trajectory (the same contacts), what no controller or wrapper can beat.

    The env is run once here (``reset(seed=0)``, random actions from ``seed``) while every physics step's ``ctrl``
    is recorded; the loop then sets that ``ctrl`` and calls ``mj_step`` on a copy of the env's MjData from the
    same reset state (and each physics step's ``xfrc_applied``, for the tasks that apply a force of their own).
    ``mj_step`` is ``mj_step1`` + ``mj_step2`` with the Euler integrator the scenes use, so the
    replay follows the env's own states (no feedback is needed). The ``ctrl`` writes (one per physics step) are
    counted in the loop's time, which makes the share of raw slightly optimistic (about 1 %).
    """
    import mujoco

    base = env.unwrapped
    model = base.model
    substeps = round(base.sim_env.control_timestep / base.sim_env.model_timestep)
    recorded: list[np.ndarray] = []
    applied: list[np.ndarray] = []
    original = mujoco.mj_step2

    def recording_step2(m, d) -> None:
        recorded.append(d.ctrl.copy())
        applied.append(d.xfrc_applied.copy())
        original(m, d)

    rng = np.random.default_rng(seed)
    env.reset(seed=0)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    start = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, base.data, start, spec)
    mujoco.mj_step2 = recording_step2  # policy_step calls mujoco.mj_step2 through the module
    try:
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(rng.uniform(env.action_space.low, env.action_space.high))
            if terminated or truncated:
                break
    finally:
        mujoco.mj_step2 = original
    controls = np.array(recorded)
    # A task that applies a force of its own at every physics step (Polish-v0's spindle, FeederInsert-v0's tool
    # vibration) writes xfrc_applied: replayed too, or the raw loop would not follow the env's trajectory.
    forces = np.array(applied) if any(row.any() for row in applied) else None
    physics = mujoco.MjData(model)
    position = [0]

    def reset() -> None:
        mujoco.mj_setState(model, physics, start, spec)
        mujoco.mj_forward(model, physics)
        position[0] = 0

    def step() -> None:
        ctrl, i = physics.ctrl, position[0]
        if forces is None:
            for row in controls[i : i + substeps]:
                ctrl[:] = row
                mujoco.mj_step(model, physics)
        else:
            xfrc = physics.xfrc_applied
            for row, force in zip(controls[i : i + substeps], forces[i : i + substeps], strict=True):
                ctrl[:] = row
                xfrc[:] = force
                mujoco.mj_step(model, physics)
        position[0] = i + substeps if i + substeps < len(controls) else 0

    return step, reset


def _scene_name(env_id: str) -> str:
    return env_id.split("/", 1)[-1]


def env_throughput(
    steps: int = 100, rounds: int = 5, ids: list[str] | None = None
) -> list[tuple[str, float, float, float, float]]:
    """Environment steps per wall-clock second and per CPU second of this process, each the median over
    ``rounds`` interleaved batches of ``steps`` random steps (CPU time is steadier on a loaded machine), and the
    smallest and largest CPU rate of the rounds (their spread).

    Rows: each registered id with the Cartesian ``variable_kd`` law and the mujoco and pinocchio models, a raw
    ``mj_step`` loop replaying each arm id's own physics (:func:`_raw_scene`: the same scene, trajectory and
    contacts as its mujoco row), and robosuite's stock OSC env and a raw ``mj_step`` loop of its scene for the
    tasks robosuite has.
    """
    import gymnasium as gym

    from .envs import register_envs, task_cards

    register_envs()

    ids = ids or [card.id for card in task_cards()]
    stock = stock_tasks()
    rng = np.random.default_rng(0)
    steppers: dict[str, Callable[[], object]] = {}
    resets: dict[str, Callable[[], object]] = {}
    keep = []
    for env_id in ids:
        for model in MODELS:
            kwargs = {"gains": "variable_kd"}
            if not _is_unit_mass(env_id):
                kwargs.update(model=model, space="cartesian")
            elif model != "mujoco":
                continue
            env = gym.make(env_id, **kwargs)
            env.reset(seed=0)
            keep.append(env)
            name = env_id if _is_unit_mass(env_id) else f"{env_id} ({model})"
            # Each round replays the same actions from the same reset: the trajectory the raw loop replays.
            actions = [np.random.default_rng(REPLAY_SEED)]
            steppers[name] = _seeded_stepper(env, actions)
            resets[name] = lambda env=env, actions=actions: _seeded_reset(env, actions)
            if model == "mujoco" and not _is_unit_mass(env_id):
                raw = _raw_name(_scene_name(env_id))
                steppers[raw], resets[raw] = _raw_scene(env, steps, REPLAY_SEED)
        if env_id in stock:  # (the env is stock_env: ``stock`` stays the id -> task mapping for the next ids)
            stock_env = _stock_env(stock[env_id])
            stock_env.reset()
            keep.append(stock_env)
            low, high = stock_env.action_spec
            name = f"robosuite {stock[env_id]} (OSC_POSE, variable)"
            steppers[name] = _stepper(stock_env, rng, low, high)
            resets[name] = stock_env.reset
            steppers[_raw_name(f"robosuite {stock[env_id]}")] = _raw_policy_step(stock_env)
            resets[_raw_name(f"robosuite {stock[env_id]}")] = stock_env.reset
    rates: dict[str, list[float]] = {name: [] for name in steppers}
    cpu_rates: dict[str, list[float]] = {name: [] for name in steppers}
    for _ in range(rounds):  # interleaved, so load from other processes hits every row alike
        for name, step in steppers.items():
            resets[name]()
            start, start_cpu = time.perf_counter(), time.process_time()
            for _ in range(steps):
                step()
            rates[name].append(steps / (time.perf_counter() - start))
            cpu_rates[name].append(steps / max(time.process_time() - start_cpu, 1e-9))
    for env in keep:
        env.close()
    return [
        (name, float(np.median(rates[name])), float(np.median(cpu_rates[name])), min(cpu_rates[name]),
         max(cpu_rates[name]))
        for name in steppers
    ]  # fmt: skip


def format_env_table(rows: list[tuple[str, float, float, float, float]]) -> str:
    """Table of steps/s (wall, CPU, the CPU rate's spread over the rounds) with each of our envs' ratio to robosuite's
    stock env of the same task, and its share of the raw ``mj_step`` loop of its own scene (CPU): the env's rate as
    a fraction of the physics alone (100 % would be an env that costs nothing beyond the physics)."""
    by_name = {row[0]: row[1:] for row in rows}
    lines = [
        "| environment | steps/s | steps per CPU-s (min-max) | vs stock (wall) | vs stock (CPU) | share of raw (CPU) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name, rate, cpu, low, high in rows:
        ratios, share = ("", ""), ""
        for env_id, task in stock_tasks().items():
            stock = by_name.get(f"robosuite {task} (OSC_POSE, variable)")
            if name.startswith(env_id) and stock:
                ratios = (f"{rate / stock[0]:.2f}x", f"{cpu / stock[1]:.2f}x")
            raw = by_name.get(_raw_name(f"robosuite {task}"))
            if raw and name == f"robosuite {task} (OSC_POSE, variable)":
                share = f"{cpu / raw[1]:.0%}"
        if not name.startswith("raw ") and " (" in name and name.startswith("impedance_gym/"):
            raw = by_name.get(_raw_name(_scene_name(name.split(" (", 1)[0])))
            if raw:
                share = f"{cpu / raw[1]:.0%}"
        lines.append(
            f"| {name} | {rate:.1f} | {cpu:.1f} ({low:.0f}-{high:.0f}) | {ratios[0]} | {ratios[1]} | {share} |"
        )
    return "\n".join(lines)


def run_env_bench(steps: int = 100, rounds: int = 5, ids: list[str] | None = None) -> str:
    """Measure, print and return the environment-throughput table."""
    import os

    start_load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    table = format_env_table(env_throughput(steps, rounds, ids))
    end_load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"Environment steps/s (20 Hz policy, 500 Hz law and physics), median of {rounds} interleaved rounds "
        f"of {steps} random steps; Cartesian variable_kd law, F/T feedback. Load average {start_load:.2f} at the "
        f"start, {end_load:.2f} at the end."
    )
    print(table)
    return table


# -- where a policy step's CPU goes (``--profile``) -------------------------------------------------------

PROFILE_CATEGORIES = (
    "physics (mj_step1/2, mj_fwdPosition/Velocity, mj_forward)",
    "the law (every physics step)",
    "robosuite: controller and bookkeeping at the first physics step",
    "robosuite: _post_action (its reward, Wipe's markers)",
    "env: action decode",
    "env: command (segment, inertia floor, spring bound)",
    "env: observation",
    "env: info",
    "env: reward terms and task checks",
    "env: inertia scale",
)
SCRIPTED_POLICY = "the scripted baseline's predict (not the env's)"
"""``bench --profile --scripted``: the category timing the policy's own CPU, left out of the policy step."""


def policy_step_profile(
    env_id: str, steps: int = 300, seed: int = 0, scripted: bool = False, **kwargs
) -> tuple[float, dict[str, float]]:
    """CPU time of one policy step of ``gym.make(env_id, **kwargs)`` (random actions from ``seed``, or with
    ``scripted`` the id's scripted baseline, ``policies.scripted.scripted_policy``; after 20 warm-up steps), µs, and
    its exclusive part per :data:`PROFILE_CATEGORIES` (the rest is ``"glue"``: the wrappers, gymnasium and the lines
    between), µs per policy step. Under ``scripted`` the policy's own CPU (:data:`SCRIPTED_POLICY`) is left out.

    Each category's calls are wrapped with a CPU timer (``time.process_time_ns``) that leaves out the calls it
    makes to another category, so the parts add up to the total. The timers themselves cost about 1 µs per call
    (some 60 per policy step), which lands in the categories timed; a step is about that much slower than in
    ``bench --envs``. The wrappers are removed afterwards.
    """
    import gymnasium as gym
    import mujoco

    from .envs import impedance_arm, register_envs, robosuite_env
    from .envs.action_space import ActionLayout
    from .train.learner_bench import step_randomly

    register_envs()
    clock = time.process_time_ns
    totals = dict.fromkeys(PROFILE_CATEGORIES, 0)
    stack = [0]
    restore: list[tuple[object, str, object | None]] = []

    def timed(category: str, function):
        def wrapper(*args, **kw):
            stack.append(0)
            start = clock()
            try:
                return function(*args, **kw)
            finally:
                elapsed = clock() - start
                totals[category] += elapsed - stack.pop()
                stack[-1] += elapsed

        return wrapper

    def wrap(owner, name: str, category: str) -> None:
        if hasattr(owner, name):
            restore.append((owner, name, vars(owner).get(name)))  # None: inherited, deleted again afterwards
            setattr(owner, name, timed(category, getattr(owner, name)))

    physics, law, robosuite_first, post = PROFILE_CATEGORIES[:4]
    for name in ("mj_step", "mj_step1", "mj_step2", "mj_forward", "mj_fwdPosition", "mj_fwdVelocity"):
        wrap(mujoco, name, physics)
    arm_class = impedance_arm.ImpedanceArm
    for name in ("compute_torque", "record_contact_force", "run_physics_steps"):
        wrap(arm_class, name, law)
    wrap(arm_class, "command", PROFILE_CATEGORIES[5])
    from .envs.robosuite_adapter import ImpedanceCompositeController  # robosuite rebuilds its instances at reset

    for name in ("set_goal", "run_controller"):
        wrap(ImpedanceCompositeController, name, robosuite_first)
    wrap(ActionLayout, "decode", PROFILE_CATEGORIES[4])
    env_class = robosuite_env.RobosuiteImpedanceEnv
    for name, category in (
        ("_observation", PROFILE_CATEGORIES[6]),
        ("_info", PROFILE_CATEGORIES[7]),
        ("_reward_terms", PROFILE_CATEGORIES[8]),
        ("_task_failure", PROFILE_CATEGORIES[8]),
        ("_is_success", PROFILE_CATEGORIES[8]),
        ("_own_inertia_diagonal", PROFILE_CATEGORIES[9]),
    ):
        wrap(env_class, name, category)  # fmt: skip
    try:
        env = gym.make(env_id, **kwargs)
        base = env.unwrapped
        sim_env = base.sim_env
        for name, category in (("_pre_action", robosuite_first), ("_post_action", post)):
            setattr(sim_env, name, timed(category, getattr(sim_env, name)))  # instance attributes: gone with the env
        rng = np.random.default_rng(seed)
        obs, _ = env.reset(seed=seed)
        if scripted:
            from .policies.scripted import scripted_policy

            policy = scripted_policy(env)
            policy.reset()
            totals[SCRIPTED_POLICY] = 0
            predict = timed(SCRIPTED_POLICY, policy.predict)

            def run(count: int) -> None:
                nonlocal obs
                for _ in range(count):
                    obs, _, terminated, truncated, _ = env.step(predict(obs)[0])
                    if terminated or truncated:
                        obs, _ = env.reset()
                        policy.reset()

        else:

            def run(count: int) -> None:
                step_randomly(env, rng, count)

        run(20)
        for key in totals:
            totals[key] = 0
        start = clock()
        run(steps)
        total = clock() - start - totals.pop(SCRIPTED_POLICY, 0)
        env.close()
    finally:
        for owner, name, original in reversed(restore):
            if original is None:
                delattr(owner, name)
            else:
                setattr(owner, name, original)
    parts = {key: value / steps / 1e3 for key, value in totals.items()}
    parts["glue (gymnasium wrappers, the env's step, policy_step)"] = (total - sum(totals.values())) / steps / 1e3
    return total / steps / 1e3, parts


def run_profile(ids: Sequence[str] | None = None, steps: int = 300, scripted: bool = False) -> str:
    """Measure, print and return the policy-step profile of each id (default: PegInHole-v1, Wipe-v0, Door-v0), under
    random actions or, with ``scripted``, each id's scripted baseline."""
    import os

    ids = list(ids or ("impedance_gym/PegInHole-v1", "impedance_gym/Wipe-v0", "impedance_gym/Door-v0"))
    results = {env_id: policy_step_profile(env_id, steps, scripted=scripted) for env_id in ids}
    names = list(next(iter(results.values()))[1])
    lines = ["| part | " + " | ".join(f"{env_id.split('/')[-1]} (µs, share)" for env_id in ids) + " |",
             "|---|" + "---:|" * len(ids)]  # fmt: skip
    for name in names:
        cells = [f"{parts[name]:.0f} ({parts[name] / total:.0%})" for total, parts in results.values()]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append("| **policy step** | " + " | ".join(f"**{total:.0f}**" for total, _ in results.values()) + " |")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    actions = "the scripted baseline, its own CPU left out" if scripted else "random actions"
    print(f"CPU per policy step by part (default kwargs, {actions}, {steps} steps after 20, exclusive CPU "
          f"time per category; timers add about 1 µs per timed call). Load average {load:.2f}.")  # fmt: skip
    table = "\n".join(lines)
    print(table)
    return table


# -- soak (``--fuzz N``) ------------------------------------------------------------------------

FUZZ_ACTION_KINDS = ("uniform", "bang_bang", "extreme", "zero", "float32_beyond")
"""How each fuzzed action is drawn: uniform in [-1, 1]; each entry -1 or 1; uniform in [-1e9, 1e9] (clipped by the
env); zeros; float32 uniform in [-1.5, 1.5]."""


@dataclasses.dataclass
class FuzzCounts:
    """What a soak of one id counted (all over every gains mode and space it ran).

    Attributes:
        steps: env steps taken. episodes: episodes started (resets). crashes: exceptions raised by ``reset`` or
        ``step`` (the env is rebuilt after one). non_finite_obs: steps whose observation (or reward) was not finite
        without ``info["sim_unstable"]``. unstable_episodes: episodes that ended ``sim_unstable``.
        errors: the first few crash messages.
    """

    steps: int = 0
    episodes: int = 0
    crashes: int = 0
    non_finite_obs: int = 0
    unstable_episodes: int = 0
    errors: list[str] = dataclasses.field(default_factory=list)


def fuzz_configs(env_id: str) -> list[dict[str, str]]:
    """gym.make kwargs the soak cycles through: every gains mode, and for the arm envs both spaces."""
    from gymnasium.envs.registration import load_env_creator

    from .envs.action_space import GAINS_MODES
    from .envs.task_card import task_card

    if _is_unit_mass(env_id):
        return [{"gains": mode} for mode in GAINS_MODES]
    spaces = load_env_creator(task_card(env_id).entry_point).spaces  # a Cartesian-only task has no joint space
    return [{"gains": mode, "space": space} for space in spaces for mode in GAINS_MODES]


def fuzz_action(rng: np.random.Generator, size: int) -> np.ndarray:
    """One action of a random :data:`FUZZ_ACTION_KINDS` kind (finite: the envs reject NaN by contract)."""
    kind = FUZZ_ACTION_KINDS[rng.integers(len(FUZZ_ACTION_KINDS))]
    if kind == "uniform":
        return rng.uniform(-1.0, 1.0, size)
    if kind == "bang_bang":
        return rng.choice([-1.0, 1.0], size)
    if kind == "extreme":
        return rng.uniform(-1e9, 1e9, size)
    if kind == "zero":
        return np.zeros(size)
    return rng.uniform(-1.5, 1.5, size).astype(np.float32)


def fuzz_env(
    env_id: str,
    kwargs: dict[str, str],
    steps: int,
    rng: np.random.Generator,
    counts: FuzzCounts,
    reset_probability: float = 0.005,
) -> None:
    """``steps`` fuzzed steps of ``gym.make(env_id, **kwargs)`` into ``counts``, resetting on episode end and at
    random (``reset_probability`` per step, with a random seed half of the time)."""
    import gymnasium as gym

    env = gym.make(env_id, **kwargs)
    size = int(env.action_space.shape[0])
    need_reset = True
    try:
        taken = 0
        while taken < steps:
            try:
                if need_reset or rng.random() < reset_probability:
                    env.reset(seed=int(rng.integers(2**31)) if rng.random() < 0.5 else None)
                    counts.episodes += 1
                    need_reset = False
                obs, reward, terminated, truncated, info = env.step(fuzz_action(rng, size))
            except Exception as error:  # a crash is what the soak counts; the env is rebuilt
                counts.crashes += 1
                if len(counts.errors) < 5:
                    counts.errors.append(f"{kwargs}: {type(error).__name__}: {error}")
                env.close()
                env = gym.make(env_id, **kwargs)
                need_reset = True
                taken += 1
                counts.steps += 1
                continue
            taken += 1
            counts.steps += 1
            unstable = bool(info.get("sim_unstable", False))
            if not unstable and not (np.isfinite(obs).all() and np.isfinite(reward)):
                counts.non_finite_obs += 1
            if unstable:
                counts.unstable_episodes += 1
            need_reset = terminated or truncated
    finally:
        env.close()


def run_fuzz(
    steps: int, ids: list[str] | None = None, chunk: int = 1000, seed: int = 0, progress: bool = True
) -> dict[str, FuzzCounts]:
    """Soak every id (or ``ids``) for ``steps`` fuzzed steps each, round-robin in chunks of ``chunk`` steps, each
    chunk in the next of :func:`fuzz_configs` (a fresh env); prints the running counts after each round."""
    from .envs import register_envs, task_cards

    register_envs()
    ids = ids or [card.id for card in task_cards()]
    rng = np.random.default_rng(seed)
    counts = {env_id: FuzzCounts() for env_id in ids}
    start = time.perf_counter()
    round_index = 0
    while any(counts[env_id].steps < steps for env_id in ids):
        for env_id in ids:
            left = steps - counts[env_id].steps
            if left <= 0:
                continue
            configs = fuzz_configs(env_id)
            fuzz_env(env_id, configs[round_index % len(configs)], min(chunk, left), rng, counts[env_id])
        round_index += 1
        if progress:
            print(f"[{time.perf_counter() - start:.0f} s, round {round_index}]", flush=True)
            print(format_fuzz_table(counts), flush=True)
    return counts


def format_fuzz_table(counts: dict[str, FuzzCounts]) -> str:
    """The table printed by ``impedance-gym bench --fuzz N``."""
    lines = [
        "| environment | steps | episodes | crashes | non-finite obs without sim_unstable | sim_unstable episodes |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for env_id, c in counts.items():
        lines.append(
            f"| {env_id} | {c.steps} | {c.episodes} | {c.crashes} | {c.non_finite_obs} | {c.unstable_episodes} |"
        )
    errors = [f"{env_id}: {e}" for env_id, c in counts.items() for e in c.errors]
    return "\n".join(lines + (["", *errors] if errors else []))


# -- training throughput (``--train``) -----------------------------------------------------------

TRAIN_GAINS = ("variable_kd", "fixed")


@dataclasses.dataclass(frozen=True)
class TrainRate:
    """Steady-state throughput of one training configuration.

    Attributes:
        steps_per_second: environment steps (summed over the envs) per wall-clock second.
        learner_share: fraction of that wall-clock spent in the algorithm's ``train()`` (gradient updates).
        steps: environment steps in the timed window.
        seconds: wall-clock length of the timed window, s.
        cpu_seconds_per_step: CPU time of the trainer and its env subprocesses per env step, s (Linux: read
            from ``/proc``; NaN elsewhere). Unlike the wall-clock rate it does not depend on other jobs' load.
    """

    steps_per_second: float
    learner_share: float
    steps: int
    seconds: float
    cpu_seconds_per_step: float = float("nan")


def _subprocess_ids(venv) -> list[int]:
    """Process ids of a SubprocVecEnv under any VecEnv wrappers (none for in-process envs)."""
    while not hasattr(venv, "processes") and hasattr(venv, "venv"):
        venv = venv.venv
    return [process.pid for process in getattr(venv, "processes", [])]


def _cpu_seconds(pids: Sequence[int]) -> float:
    """CPU time (user + system) of this process and of ``pids``, s; NaN where ``/proc`` is missing."""
    import os

    total = time.process_time()
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat", encoding="ascii") as handle:
                fields = handle.read().rsplit(")", 1)[1].split()
        except OSError:
            return float("nan")
        total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime
    return total


class _RandomStepper:
    """One env of ``env_id`` stepping uniformly random actions, resetting at episode ends (for rate probes).

    With ``config`` (a :class:`~impedance_gym.train.config.TrainConfig`) it is the training's own env instead:
    the same kwargs and wrappers; under a ``ResidualWrapper`` it steps zero residuals, i.e. the task's
    scripted baseline, the policy a residual run starts from, so its steps are the contact steps the training
    takes (random actions would touch the table or the door less often).
    """

    def __init__(self, env_id: str, gains: str, seed: int = 0, config=None) -> None:
        import gymnasium as gym

        from .envs import register_envs

        register_envs()
        self.zero_actions = False
        if config is None:
            self.env = gym.make(env_id, gains=gains)
        else:
            from .policies.artifacts import env_wrappers
            from .policies.residual import ResidualWrapper
            from .train.envs import make_env

            self.env = make_env(config.env_id, config.env_kwargs, env_wrappers(config.hyperparams))
            layer = self.env
            while isinstance(layer, gym.Wrapper) and not self.zero_actions:
                self.zero_actions = isinstance(layer, ResidualWrapper)
                layer = layer.env
        self.env.reset(seed=seed)
        self.env.action_space.seed(seed)

    cpu_seconds = 0.0
    """CPU time of this process spent in :meth:`run` so far, s."""

    def run(self, steps: int) -> float:
        """Step ``steps`` times; return the wall-clock seconds it took (the CPU time adds to ``cpu_seconds``)."""
        env = self.env
        zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype) if self.zero_actions else None
        start, start_cpu = time.perf_counter(), time.process_time()
        for _ in range(steps):
            action = zero if zero is not None else env.action_space.sample()
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        self.cpu_seconds += time.process_time() - start_cpu
        return time.perf_counter() - start

    def close(self) -> None:
        self.env.close()


def env_rate(env_id: str, gains: str, steps: int = 300, seed: int = 0) -> float:
    """Wall-clock steps/s of one env in this process stepping uniformly random actions."""
    stepper = _RandomStepper(env_id, gains, seed)
    try:
        stepper.run(5)  # warm-up
        return steps / stepper.run(steps)
    finally:
        stepper.close()


@dataclasses.dataclass(frozen=True)
class TrainBench:
    """One row of ``bench --train``: a training configuration beside one env process, measured interleaved.

    Attributes:
        env_steps_per_second: one env process of the same configuration (the scripted baseline under a
            ResidualWrapper, else random actions; wall clock), over the probes.
        train: the training throughput over the same period (probes excluded).
        env_steps_per_cpu_second: the same probes per CPU-second of the process (what ``bench --envs``
            calls steps per CPU-s: the env's cost without the other processes' load).
    """

    env_steps_per_second: float
    train: TrainRate
    env_steps_per_cpu_second: float = float("nan")

    @property
    def ratio(self) -> float:
        return self.train.steps_per_second / self.env_steps_per_second


def training_rate(
    config, skip: int, measure: int, probe_env: bool = False, probe_steps: int = 100, probe_every: float = 0.0
):
    """Steady-state training throughput of ``config`` (a :class:`~impedance_gym.train.config.TrainConfig`).

    The run trains ``skip + measure`` steps without evaluations, checkpoints or files. Time is read at the
    start of every rollout (each ``train_freq`` cycle of an off-policy algorithm, each ``n_steps`` rollout of
    PPO), so the window runs from the first rollout start at or after ``skip`` steps (past ``learning_starts``:
    start-up, imports and the random warm-up are excluded) to the end; the learner's share is the time spent
    in ``model.train()`` within that window.

    With ``probe_env``, one more env of the same configuration (kwargs and wrappers) steps ``probe_steps`` steps
    of the policy the run starts from (the scripted baseline under a ``ResidualWrapper``, else random actions) in
    this process at the first rollout start after each ``probe_every`` seconds of the window, while the training
    envs wait, so the env rate is measured under the same load as the training; the probes' time is left out of
    the training's. The default, 0 s, probes at every rollout start: a 6000-step window of a contact task holds
    only about six. Returns a :class:`TrainBench` then, else a :class:`TrainRate`.
    """
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    from .policies.artifacts import algo_class
    from .train.algos import algo_kwargs
    from .train.envs import make_training_env

    torch.set_num_threads(config.run.torch_threads)
    stepper = _RandomStepper(config.env_id, config.gains, config.seed + 7, config) if probe_env else None
    venv = make_training_env(config, None)
    probes = {"seconds": 0.0, "steps": 0, "last": -math.inf}
    try:
        kwargs = algo_kwargs(config.hyperparams, venv.action_space)
        model = algo_class(config.algo)(env=venv, seed=config.seed, device=config.run.device, **kwargs)
        learner = [0.0]
        update = model.train

        def timed_train(*args, **kw):
            began = time.perf_counter()
            try:
                return update(*args, **kw)
            finally:
                learner[0] += time.perf_counter() - began

        model.train = timed_train
        marks: list[tuple[int, float, float, float, float]] = []
        pids = _subprocess_ids(venv)

        def cpu() -> float:  # the probe's own CPU time is not the training's
            return _cpu_seconds(pids) - (stepper.cpu_seconds if stepper is not None else 0.0)

        class Marks(BaseCallback):
            def _on_rollout_start(self) -> None:
                now = time.perf_counter()
                if stepper is not None and self.num_timesteps >= skip and now - probes["last"] >= probe_every:
                    probes["seconds"] += stepper.run(probe_steps)
                    probes["steps"] += probe_steps
                    probes["last"] = time.perf_counter()
                marks.append((self.num_timesteps, time.perf_counter(), learner[0], probes["seconds"], cpu()))

            def _on_step(self) -> bool:
                return True

        if stepper is not None:
            stepper.run(5)  # warm-up
            stepper.cpu_seconds = 0.0
        model.learn(total_timesteps=skip + measure, callback=Marks())
        marks.append((model.num_timesteps, time.perf_counter(), learner[0], probes["seconds"], cpu()))
    finally:
        venv.close()
        if stepper is not None:
            stepper.close()
    first = next(m for m in marks if m[0] >= skip)
    last = marks[-1]
    seconds = (last[1] - first[1]) - (last[3] - first[3])
    steps = last[0] - first[0]
    rate = TrainRate(steps / seconds, (last[2] - first[2]) / seconds, steps, seconds, (last[4] - first[4]) / steps)
    if stepper is None:
        return rate
    return TrainBench(probes["steps"] / probes["seconds"], rate, probes["steps"] / max(stepper.cpu_seconds, 1e-9))


def train_bench(
    ids: Sequence[str] | None = None, gains_modes: Sequence[str] = TRAIN_GAINS, skip: int = 1500, measure: int = 3000
) -> list[tuple[str, str, str, TrainBench]]:
    """``(env id, gains, algo, TrainBench)`` of each task's default training configuration (its YAML's
    ``default: true``), without evaluations or checkpoints, with one env process probed in the same run."""
    from .train.config import resolve_config

    rows = []
    for env_id in ids or contact_tasks():
        for gains in gains_modes:
            config = resolve_config(env_id, None, gains, run={"eval_freq": 0, "checkpoint_freq": 0})
            rows.append((env_id, gains, config.algo, training_rate(config, skip, measure, probe_env=True)))
    return rows


def format_train_table(rows: list[tuple[str, str, str, TrainBench]]) -> str:
    """The table printed by ``impedance-gym bench --train``."""
    lines = [
        "| environment | gains | default | env steps/s (one process) | env steps per CPU-s | training steps/s "
        "| ratio | learner share | training steps per CPU-s |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for env_id, gains, algo, bench in rows:
        lines.append(
            f"| {env_id} | {gains} | {algo} | {bench.env_steps_per_second:.1f} | "
            f"{bench.env_steps_per_cpu_second:.1f} | {bench.train.steps_per_second:.1f} | {bench.ratio:.2f}x | "
            f"{bench.train.learner_share:.0%} | {1.0 / bench.train.cpu_seconds_per_step:.1f} |"
        )
    return "\n".join(lines)


def run_train_bench(
    ids: Sequence[str] | None = None, gains_modes: Sequence[str] = TRAIN_GAINS, skip: int = 1500, measure: int = 3000
) -> str:
    """Measure, print and return the training-throughput table."""
    import os

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    table = format_train_table(train_bench(ids, gains_modes, skip, measure))
    print(
        f"Training throughput of each task's default configuration (no evaluations or checkpoints), timed from the "
        f"first rollout after {skip} steps over {measure} steps; one env of the same configuration (its wrappers; "
        f"the scripted baseline, zero residuals, under a ResidualWrapper, else random actions) is probed in the "
        f"same process for 100 steps at every rollout start (its time left out of the training's). Load average "
        f"at the end: {load:.2f}."
    )
    print(table)
    return table


# -- UnitMass-v0 batched (``--vector``) ------------------------------------------------------------


def vector_throughput(num_envs: int = 256, steps: int = 200, rounds: int = 5) -> tuple[float, float]:
    """Steps per CPU-second of one UnitMass-v0 and of its ``num_envs``-body VectorEnv (counting every body's
    step), each the median of ``rounds`` interleaved rounds of random actions, in this one process (one core)."""
    import gymnasium as gym

    from .envs import register_envs

    register_envs()
    single = gym.make("impedance_gym/UnitMass-v0")
    vector = gym.make_vec("impedance_gym/UnitMass-v0", num_envs=num_envs, vectorization_mode="vector_entry_point")
    single.reset(seed=0)
    vector.reset(seed=0)
    single.action_space.seed(0)
    vector.action_space.seed(0)
    vector_steps = max(1, steps * 4 // num_envs) if num_envs > 1 else steps
    single_rates, vector_rates = [], []
    for _ in range(rounds):
        start = time.process_time()
        for _ in range(steps):
            _, _, terminated, truncated, _ = single.step(single.action_space.sample())
            if terminated or truncated:
                single.reset()
        single_rates.append(steps / max(time.process_time() - start, 1e-9))
        start = time.process_time()
        for _ in range(vector_steps):
            vector.step(vector.action_space.sample())  # NEXT_STEP autoreset: ended bodies reset on their own
        vector_rates.append(vector_steps * num_envs / max(time.process_time() - start, 1e-9))
    single.close()
    vector.close()
    return float(np.median(single_rates)), float(np.median(vector_rates))


def run_vector_bench(num_envs: int = 256, steps: int = 200, rounds: int = 5) -> str:
    """Measure, print and return the UnitMass single vs batched table."""
    single, vector = vector_throughput(num_envs, steps, rounds)
    table = "\n".join(
        [
            "| UnitMass-v0 | steps per CPU-second | vs single |",
            "|---|---:|---:|",
            f"| single env (gym.make) | {single:.0f} | 1.00x |",
            f"| VectorEnv, N = {num_envs} (gym.make_vec, vector_entry_point) | {vector:.0f} | {vector / single:.1f}x |",
        ]
    )
    print(f"UnitMass-v0, random actions, median of {rounds} interleaved rounds, one process (one core).")
    print(table)
    return table
