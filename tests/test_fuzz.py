"""Fuzzing every registered environment through its public API (issue 6).

A hypothesis state machine drives every registered env (each built once per module: robosuite builds are slow;
plus UnitMass with fixed and variable_full gains and Reach in joint space) with random sequences of:

* bursts of actions: in [-1, 1], extreme finite ones (up to ±1e9, clipped), float32 / float64 arrays, lists;
* rejected actions: NaN or inf entries, wrong shapes;
* resets with and without a seed;
* ``env.unwrapped.set_external_wrench(w)``: None, small, huge (1e4 N .. 1e9 N: the sim may diverge) and
  rejected (non-finite, wrong shape; UnitMass also rejects entries 1..5 that are not zero).

Invariants after every operation:

* the only exception is the documented ValueError, with one of the documented messages, and a rejected call
  changes nothing (the full MuJoCo state ``mjSTATE_INTEGRATION``, ``elapsed_steps``, ``arm.substep``, the
  virtual trajectory, gains, external wrench, both random generators and the TimeLimit counter; for UnitMass
  every attribute of the env);
* a step's observation, reward and ``info["tau_cmd"]`` are finite, unless ``info["sim_unstable"]``, which
  always comes with ``terminated=True``; the next reset then gives a finite observation;
* a step without a huge wrench in the episode never diverges (extreme actions are clipped, not harmful);
* ``reset(seed=s)`` gives the same observation whatever happened before (a diverged episode, a wrench, ...).
"""

from __future__ import annotations

import copy
import dataclasses
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from hypothesis import HealthCheck, event, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from hypothesis.stateful import RuleBasedStateMachine, initialize, precondition, rule, run_state_machine_as_test

import impedance_gym  # noqa: F401  (registers the ids)
from impedance_gym.envs import ENVIRONMENTS

UNIT_MASS = "impedance_gym/UnitMass-v0"
UNIT_MASS_IDS = (UNIT_MASS, "impedance_gym/UnitMass-v1")  # one numpy body (no arm)
ENV_IDS = [row.id for row in ENVIRONMENTS]
CASES: list[tuple[str, tuple[tuple[str, str], ...]]] = [
    *((env_id, ()) for env_id in ENV_IDS),  # each env as registered (Cartesian, variable_kd)
    (UNIT_MASS, (("gains", "fixed"),)),  # the smallest action (size 1)
    (UNIT_MASS, (("gains", "variable_full"),)),
    ("impedance_gym/Reach-v0", (("space", "joint"), ("gains", "variable_full"))),  # joint space, size 28
]
"""(id, gym.make keyword arguments) of every env fuzzed."""

ACTION_NOT_FINITE = "action must be finite, got NaN or inf"
WRENCH_NOT_FINITE = "wrench must be finite, got NaN or inf"
WRENCH_NOT_ALONG_X = "wrench must act along x only (the body moves along x), got non-zero entries 1..5"
HUGE_WRENCH = dict.fromkeys(UNIT_MASS_IDS, 100.0)
ROBOSUITE_HUGE_WRENCH = 1e3
"""A force (N) or torque (N·m) above this may make the simulation diverge; below it nothing may. (UnitMass calls
a position beyond 100 m diverged: 1 kN moves it that far at its softest 10 N/m.)"""

# (max_examples, stateful_step_count): UnitMass steps in ~0.2 ms, the robosuite envs in 10-40 ms.
BUDGET = dict.fromkeys(UNIT_MASS_IDS, (150, 40))
ROBOSUITE_BUDGET = (40, 30)


def action_shape_message(n: int, shape: tuple[int, ...]) -> str:
    return f"action must have shape ({n},), got {shape}"


def wrench_shape_message(shape: tuple[int, ...]) -> str:
    return f"wrench must have shape (6,), got {shape}"


# -- one env per id for the whole module ---------------------------------------------------------
_ENVS: dict[tuple[str, tuple[tuple[str, str], ...]], gym.Env] = {}
_RESET_OBSERVATIONS: dict[tuple[str, str, int], np.ndarray] = {}


def cached_env(env_id: str, kwargs: tuple[tuple[str, str], ...] = ()) -> gym.Env:
    if (env_id, kwargs) not in _ENVS:
        _ENVS[env_id, kwargs] = gym.make(env_id, **dict(kwargs))
    return _ENVS[env_id, kwargs]


@pytest.fixture(scope="module", autouse=True)
def _close_envs():
    yield
    for env in _ENVS.values():
        env.close()
    _ENVS.clear()
    _RESET_OBSERVATIONS.clear()


# -- snapshots of everything a rejected call must leave alone -----------------------------------
def _copy_rng(rng: np.random.Generator) -> dict[str, Any]:
    return copy.deepcopy(rng.bit_generator.state)


def time_limit(env: gym.Env) -> gym.wrappers.TimeLimit:
    """The TimeLimit wrapper in ``env``'s stack (the ids' EpisodeLength wrapper sits outside it)."""
    while not isinstance(env, gym.wrappers.TimeLimit):
        env = env.env
    return env


def snapshot(env: gym.Env) -> dict[str, Any]:
    base = env.unwrapped
    common = {"time_limit": time_limit(env)._elapsed_steps, "np_random": _copy_rng(base.np_random)}
    if not hasattr(base, "sim_env"):  # UnitMass: pure Python state, copy all of it
        attributes = {key: value for key, value in vars(base).items() if key not in ("_np_random", "spec")}
        return {**common, "attributes": copy.deepcopy(attributes)}
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(base.model, spec))
    mujoco.mj_getState(base.model, base.data, state, spec)
    arm = base.arm
    return {
        **common,
        "mujoco": state,
        "elapsed_steps": base.elapsed_steps,
        "substep": arm.substep,
        "segment": copy.deepcopy(arm.segment),
        "target": copy.deepcopy(arm.target),
        "gains": copy.deepcopy(arm.gains),
        "external_wrench": copy.deepcopy(arm.external_wrench),
        "tau_cmd": arm.tau_cmd.copy(),
        "unstable": arm.unstable,
        "clipped_steps": arm.clipped_steps,
        "warnings": base._warnings,
        "sim_rng": _copy_rng(base.sim_env.rng),
    }


def assert_same(before: Any, after: Any, path: str = "state") -> None:
    """Recursive equality (NaN equals NaN: a diverged state must stay exactly as it was too)."""
    assert type(before) is type(after), f"{path}: {type(before).__name__} became {type(after).__name__}"
    if isinstance(before, np.ndarray):
        assert before.shape == after.shape and before.dtype == after.dtype, f"{path}: array changed shape/dtype"
        assert np.array_equal(before, after, equal_nan=before.dtype.kind in "fc"), f"{path} changed"
    elif isinstance(before, dict):
        assert before.keys() == after.keys(), f"{path}: keys changed"
        for key in before:
            assert_same(before[key], after[key], f"{path}[{key!r}]")
    elif isinstance(before, (list, tuple)):
        assert len(before) == len(after), f"{path}: length changed"
        for i, (a, b) in enumerate(zip(before, after, strict=True)):
            assert_same(a, b, f"{path}[{i}]")
    elif isinstance(before, np.random.Generator):
        assert_same(before.bit_generator.state, after.bit_generator.state, f"{path}.bit_generator")
    elif dataclasses.is_dataclass(before):
        for field in dataclasses.fields(before):
            assert_same(getattr(before, field.name), getattr(after, field.name), f"{path}.{field.name}")
    elif isinstance(before, float):
        assert before == after or (np.isnan(before) and np.isnan(after)), f"{path}: {before!r} -> {after!r}"
    elif hasattr(before, "__dict__") or hasattr(before, "__slots__"):
        slots = [name for cls in type(before).__mro__ for name in getattr(cls, "__slots__", ())]
        names = sorted(set(getattr(before, "__dict__", {})) | {s for s in slots if hasattr(before, s)})
        for name in names:
            assert_same(getattr(before, name), getattr(after, name), f"{path}.{name}")
    else:
        assert before == after, f"{path}: {before!r} -> {after!r}"


# -- strategies ----------------------------------------------------------------------------------
action_elements = st.one_of(
    st.floats(-1.0, 1.0),
    st.floats(-1.5, 1.5),
    st.floats(-1e9, 1e9),
    st.sampled_from([-1e9, 1e9, -1.0, 1.0, 0.0]),
)


def actions(n: int) -> st.SearchStrategy:
    """Finite actions of the right shape, in and far outside [-1, 1], as float64, float32 or a list."""
    return st.one_of(
        arrays(np.float64, n, elements=action_elements),
        arrays(np.float32, n, elements=st.floats(-1.0, 1.0, width=32)),
        st.lists(action_elements, min_size=n, max_size=n),
    )


@st.composite
def non_finite_actions(draw: st.DrawFn, n: int) -> np.ndarray:
    action = draw(arrays(np.float64, n, elements=action_elements))
    bad = draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=n, unique=True))
    action[bad] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
    return action


@st.composite
def wrongly_shaped(draw: st.DrawFn, good: int) -> Any:
    """An array (maybe holding NaN: the shape is checked first) of any shape but (good,), or a plain float."""
    shapes = [(), (0,), (good + 1,), (good - 1,), (1, good), (good, 1), (2, good), (good * 2,)]
    shape = draw(st.sampled_from([s for s in shapes if s != (good,)]))
    if shape == () and draw(st.booleans()):
        return draw(st.floats(-1.0, 1.0))
    return draw(arrays(np.float64, shape, elements=st.floats(allow_nan=True, allow_infinity=True)))


wrench_elements = st.one_of(
    st.floats(-50.0, 50.0),
    st.floats(-1e4, 1e4),
    st.sampled_from([0.0, 1e4, -1e4, 1e6, -1e9, 1e9]),
)


@st.composite
def wrenches(draw: st.DrawFn, along_x_only: bool) -> np.ndarray | None:
    """None or a finite (6,) wrench; for UnitMass mostly along x (a wrench elsewhere is rejected)."""
    if draw(st.integers(0, 4)) == 0:
        return None
    wrench = draw(arrays(np.float64, 6, elements=wrench_elements))
    if along_x_only and draw(st.integers(0, 3)) > 0:
        wrench[1:] = 0.0
    return wrench


@st.composite
def non_finite_wrenches(draw: st.DrawFn) -> np.ndarray:
    wrench = draw(arrays(np.float64, 6, elements=wrench_elements))
    bad = draw(st.lists(st.integers(0, 5), min_size=1, max_size=6, unique=True))
    wrench[bad] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
    return wrench


# -- the state machine ---------------------------------------------------------------------------
class EnvMachine(RuleBasedStateMachine):
    """Random operations on one cached env; ``env_id`` and ``kwargs`` are set by :func:`machine_for`."""

    env_id: ClassVar[str]
    kwargs: ClassVar[tuple[tuple[str, str], ...]]

    def __init__(self) -> None:
        super().__init__()
        self.env = cached_env(self.env_id, self.kwargs)
        self.base = self.env.unwrapped
        self.n = int(self.env.action_space.shape[0])
        self.unit_mass = self.env_id in UNIT_MASS_IDS
        self.done = True
        self.diverged = False  # the last step reported sim_unstable and no reset followed
        self.huge_wrench = False  # a wrench above HUGE_WRENCH acted in this episode

    # -- helpers --
    def _reset(self, seed: int | None) -> None:
        obs, info = self.env.reset(seed=seed)
        assert obs.dtype == np.float32 and obs.shape == self.env.observation_space.shape
        assert np.isfinite(obs).all(), f"reset(seed={seed}) gave a non-finite observation {obs}"
        assert np.isfinite(info["tau_cmd"]).all()
        assert not info["sim_unstable"]
        if seed is not None:
            # The same seed, the same start, whatever came before (a divergence, a wrench, a rejected call...).
            first = _RESET_OBSERVATIONS.setdefault((self.env_id, repr(self.kwargs), seed), obs.copy())
            np.testing.assert_array_equal(obs, first, err_msg=f"reset(seed={seed}) depends on the history")
        self.done, self.diverged, self.huge_wrench = False, False, False
        if self.unit_mass:
            assert self.base._push == 0.0, "reset must clear the external wrench"
        else:
            assert self.base.arm.user_wrench is None, "reset must clear the external wrench"
            if not self.base.applies_tool_force:  # a task's own tool force (a spindle) stays
                assert self.base.arm.external_wrench is None
                assert not self.base.data.xfrc_applied.any(), "reset must clear the applied wrench"

    def _rejected(self, call, expected: str) -> None:
        before = snapshot(self.env)
        with pytest.raises(ValueError) as raised:
            call()
        assert str(raised.value) == expected
        assert_same(before, snapshot(self.env))

    # -- rules --
    # A seeded first reset: the env is cached across examples, so an unseeded one would continue the
    # previous example's generator and make replays (and hypothesis's shrinking) non-deterministic.
    @initialize(seed=st.integers(0, 5))
    def start(self, seed: int) -> None:
        self._reset(seed)

    @rule(seed=st.none() | st.integers(0, 5))
    def reset(self, seed: int | None) -> None:
        self._reset(seed)

    @precondition(lambda self: not self.done)
    @rule(data=st.data())
    def steps(self, data: st.DataObject) -> None:
        """A burst of steps (up to the episode's end), so the slow envs get many steps per example."""
        # Drawn up front, so what is drawn never depends on when the episode ends.
        burst = data.draw(st.lists(actions(self.n), min_size=1, max_size=8), label="burst")
        for action in burst:
            self._step(action)
            if self.done:
                return

    def _step(self, action: Any) -> None:
        obs, reward, terminated, truncated, info = self.env.step(action)
        assert obs.dtype == np.float32 and obs.shape == self.env.observation_space.shape
        assert isinstance(reward, float) and np.isfinite(reward)
        if info["sim_unstable"]:
            assert terminated, "a diverged step must terminate the episode"
            assert self.huge_wrench, "the sim diverged without a huge external wrench (extreme actions are clipped)"
            self.diverged = True
            event("diverged")
        else:
            assert np.isfinite(obs).all(), f"non-finite observation without sim_unstable: {obs}"
            assert np.isfinite(info["tau_cmd"]).all(), f"non-finite tau_cmd without sim_unstable: {info['tau_cmd']}"
        self.done = terminated or truncated
        event("step")

    @rule(data=st.data())
    def step_rejected(self, data: st.DataObject) -> None:
        if data.draw(st.booleans(), label="non-finite (else wrong shape)"):
            action = data.draw(non_finite_actions(self.n), label="action")
            expected = ACTION_NOT_FINITE
        else:
            action = data.draw(wrongly_shaped(self.n), label="action")
            expected = action_shape_message(self.n, np.shape(action))
        self._rejected(lambda: self.env.step(action), expected)

    @rule(data=st.data())
    def set_wrench(self, data: st.DataObject) -> None:
        wrench = data.draw(wrenches(self.unit_mass), label="wrench")
        if self.unit_mass and wrench is not None and wrench[1:].any():
            self._rejected(lambda: self.base.set_external_wrench(wrench), WRENCH_NOT_ALONG_X)
            return
        self.base.set_external_wrench(wrench)
        if wrench is not None and np.abs(wrench).max() > HUGE_WRENCH.get(self.env_id, ROBOSUITE_HUGE_WRENCH):
            self.huge_wrench = True
        if self.unit_mass:
            assert self.base._push == (0.0 if wrench is None else wrench[0])
        elif wrench is None:
            assert self.base.arm.user_wrench is None
            if not self.base.applies_tool_force:
                assert self.base.arm.external_wrench is None
                assert not self.base.data.xfrc_applied.any()
        else:
            np.testing.assert_array_equal(self.base.arm.user_wrench, wrench)
            assert self.base.arm.user_wrench is not wrench, "the env must copy the caller's array"
            if not self.base.applies_tool_force:
                np.testing.assert_array_equal(self.base.arm.external_wrench, wrench)

    @rule(data=st.data())
    def set_wrench_rejected(self, data: st.DataObject) -> None:
        if data.draw(st.booleans(), label="non-finite (else wrong shape)"):
            wrench = data.draw(non_finite_wrenches(), label="wrench")
            expected = WRENCH_NOT_FINITE
        else:
            wrench = data.draw(wrongly_shaped(6), label="wrench")
            expected = wrench_shape_message(np.shape(wrench))
        self._rejected(lambda: self.base.set_external_wrench(wrench), expected)

    def teardown(self) -> None:
        if self.diverged:  # the reset after a divergence must give a sane start
            self._reset(None)


def machine_for(env_id: str, kwargs: tuple[tuple[str, str], ...]) -> type[EnvMachine]:
    name = "_".join(["Machine", env_id.split("/")[-1].replace("-", "_"), *(value for _, value in kwargs)])
    return type(name, (EnvMachine,), {"env_id": env_id, "kwargs": kwargs})


@pytest.mark.slow
@pytest.mark.parametrize(("env_id", "kwargs"), CASES, ids=[f"{i}{dict(k) if k else ''}" for i, k in CASES])
def test_random_operations_keep_the_env_sane(env_id, kwargs):
    examples, steps = BUDGET.get(env_id, ROBOSUITE_BUDGET)
    if kwargs and env_id == UNIT_MASS:  # its variants get a third of its budget
        examples //= 3
    run_state_machine_as_test(
        machine_for(env_id, kwargs),
        settings=settings(
            max_examples=examples,
            stateful_step_count=steps,
            deadline=None,
            database=None,
            suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large],
        ),
    )


def test_huge_wrench_divergence_is_flagged_and_recovered():
    """The fuzzer's divergence path, deterministically: a 1e9 N push ends the episode with its flag, not a raise."""
    for env_id in ENV_IDS:
        env = cached_env(env_id)
        env.reset(seed=0)
        env.unwrapped.set_external_wrench(np.array([1e9, 0.0, 0.0, 0.0, 0.0, 0.0]))
        for _ in range(5):
            obs, reward, terminated, _truncated, info = env.step(np.zeros(env.action_space.shape))
            if terminated:
                break
        assert info["sim_unstable"] and terminated, f"{env_id}: a 1e9 N push did not end the episode as unstable"
        assert np.isfinite(reward)
        obs, info = env.reset()
        assert np.isfinite(obs).all() and not info["sim_unstable"]
        obs, _, terminated, _, info = env.step(np.zeros(env.action_space.shape))
        assert np.isfinite(obs).all() and not terminated and not info["sim_unstable"], f"{env_id}: not recovered"


@pytest.mark.slow
def test_soak_of_every_id_has_no_crash_and_no_silent_nan():
    """``impedance-gym bench --fuzz N``, short: random, bang-bang, extreme and zero actions in every gains mode and
    space of every id, with resets. No crash, no non-finite observation or reward without ``sim_unstable``, and
    (actions alone, no external wrench) no divergence either."""
    from impedance_gym.bench import run_fuzz

    counts = run_fuzz(160, chunk=20, seed=1, progress=False)
    for env_id, c in counts.items():
        assert c.steps == 160 and c.episodes >= 8, (env_id, c)  # eight configs of 20 steps (UnitMass: four)
        assert c.crashes == 0 and c.non_finite_obs == 0 and c.unstable_episodes == 0, (env_id, c)
