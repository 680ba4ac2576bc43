"""impedance_gym/UnitMass-v0: API conformance, determinism, the seed's closed loop, and the task's design claims."""

import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import impedance_gym
from impedance_gym.control import InvalidGainsError, NonFiniteError, ShapeError
from impedance_gym.control.trajectory import JointSegment
from impedance_gym.envs import ENVIRONMENTS, register_envs
from impedance_gym.envs.action_space import GAINS_MODES
from impedance_gym.envs.unit_mass_v0 import DEFAULT_FIXED_GAINS, OBSERVATION_LAYOUT, VIRTUAL_RANGE, UnitMassEnv

ENV_ID = "impedance_gym/UnitMass-v0"
ACTION_SIZE = {"fixed": 1, "variable_k": 2, "variable_kd": 3, "variable_full": 4}
CLOSED_LOOP_TOL = 1e-9


def make(**kwargs):
    return gym.make(ENV_ID, **kwargs)


def random_actions(n, size, seed=0, scale=1.0):
    return (scale * np.random.default_rng(seed).uniform(-1, 1, (n, size))).astype(np.float32)


def same(a, b):
    """Exact equality of observations, rewards or info dicts (arrays compared element-wise)."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    return np.array_equal(np.asarray(a), np.asarray(b))


# -- scripted policies (the task's design claims, and the numbers in the report) ----------------------------
CONTACT = 0.5  # N: a peak force above this during a step means the body touched the wall
OBS = {name: s.start for name, s in OBSERVATION_LAYOUT.slices().items() if s.stop - s.start == 1}
"""Index of each scalar observation entry, by name (position, velocity, force, peak_force, goal, ...)."""


def _approach(env, obs, creep):
    """Goal increment before contact: full speed to 3 sigma before the surface estimate, then `creep` m/step."""
    u = env.unwrapped
    goal, estimate = float(obs[OBS["goal"]]), float(obs[OBS["surface_estimate"]])
    standoff = estimate - 3.0 * u.surface_noise
    if goal < standoff - 1e-4:
        return min(standoff - goal, u.max_increment)
    return creep


def fixed_gain_press(env, obs, state, *, creep):
    """Fixed gains: approach, then proportional control of the force through the virtual goal."""
    u = env.unwrapped
    state["contact"] = state.get("contact", False) or obs[OBS["peak_force"]] > CONTACT
    if state["contact"]:
        series = 1.0 / (1.0 / u.layout.fixed.K[0] + 1.0 / u.wall_stiffness)
        dgoal = float(np.clip(0.5 * (np.mean(u.force_band) - obs[OBS["force"]]) / series, -creep, creep))
    else:
        dgoal = _approach(env, obs, creep)
    return u.layout.encode(np.clip(dgoal / u.max_increment, -1, 1)).astype(np.float32)


def gain_schedule(env, obs, state, *, K_entry=30.0, zeta=1.0, max_ratio=4.0, nudge=0.003):
    """variable_kd: compliant entry at full speed; on contact hold the goal and stiffen until the force is in band."""
    u, layout = env.unwrapped, env.unwrapped.layout
    target = float(np.mean(u.force_band))
    low, high = float(layout.bounds.K[0][0]), float(layout.bounds.K[1][0])
    force, peak = float(obs[OBS["force"]]), float(obs[OBS["peak_force"]])
    dgoal = 0.0
    if not state.get("contact") and peak > CONTACT:
        state["contact"], state["K"] = True, K_entry
    if state.get("contact"):
        # Resting on the wall the force scales with K at a held goal; off it (bounced, or the goal short of the
        # surface) stiffen all the same and nudge the goal on.
        state["K"] *= float(np.clip(target / max(force, CONTACT), 1.0 / max_ratio, max_ratio))
        state["K"] = stiffness = float(np.clip(state["K"], low, high))
        if stiffness >= 0.999 * high or force <= CONTACT:
            series = 1.0 / (1.0 / stiffness + 1.0 / u.wall_stiffness)
            dgoal = float(np.clip(0.5 * (target - force) / series, -nudge, nudge))
    else:
        stiffness, dgoal = K_entry, _approach(env, obs, u.max_increment)
    return layout.encode(np.clip(dgoal / u.max_increment, -1, 1), K=stiffness, damping_ratio=zeta).astype(np.float32)


def rollout(env, policy, seed, **kwargs):
    obs, info = env.reset(seed=seed)
    state, total, done, first_in_band = {}, 0.0, False, None
    steps = 0
    while not done:
        action = env.action_space.sample() if policy is None else policy(env, obs, state, **kwargs)
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        steps += 1
        if first_in_band is None and info["hold_time"] > 0:
            first_in_band = steps
        done = terminated or truncated
    return {"return": total, "success": info["is_success"], "over_limit": terminated, "first_in_band": first_in_band}


def evaluate(env, policy, seeds, **kwargs):
    runs = [rollout(env, policy, seed, **kwargs) for seed in seeds]
    first = [r["first_in_band"] for r in runs if r["first_in_band"] is not None]
    return {
        "return": float(np.mean([r["return"] for r in runs])),
        "success": float(np.mean([r["success"] for r in runs])),
        "over_limit": float(np.mean([r["over_limit"] for r in runs])),
        "first_in_band": float(np.mean(first)) if first else math.inf,
    }


# -- registration and API conformance ------------------------------------------------------------------------
def test_import_registers_unit_mass_with_a_string_entry_point_and_a_time_limit():
    spec = gym.spec(ENV_ID)
    assert spec.entry_point == "impedance_gym.envs.unit_mass_v0:UnitMassEnv"
    assert spec.max_episode_steps == 60
    assert any(row.id == ENV_ID for row in ENVIRONMENTS)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # re-registering would warn
        register_envs()
        register_envs()
    assert gym.spec(ENV_ID) is spec
    assert impedance_gym.register_envs is register_envs


def _only_unbounded_observation_warnings(caught):
    # Gymnasium also warns that v0 "is out of date" once a v1 of the id is registered (UnitMass-v1).
    expected = ("infinity", "is out of date")
    return [str(w.message) for w in caught if not any(text in str(w.message) for text in expected)]


@pytest.mark.parametrize("mode", GAINS_MODES)
def test_gymnasium_and_sb3_env_checkers_pass_for_every_gains_mode(mode):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = make(gains=mode)
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped, warn=True)
        check_env(make(gains=mode, render_mode="ansi").unwrapped)
    assert _only_unbounded_observation_warnings(caught) == []
    assert env.action_space.shape == (ACTION_SIZE[mode],)
    assert env.action_space.dtype == np.float32
    obs, _ = env.reset(seed=0)
    assert obs.dtype == env.observation_space.dtype == np.float32
    assert obs.shape == env.observation_space.shape == (11,)


def test_ansi_render_returns_one_line():
    env = make(render_mode="ansi")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    text = env.render()
    assert isinstance(text, str) and "\n" not in text and "F=" in text
    assert make().unwrapped.render() is None
    with pytest.raises(ValueError, match="render_mode must be None or one of"):
        UnitMassEnv(render_mode="human")


# -- keyword arguments ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("kwarg", ["robot", "space", "model", "ext_force_source", "not_a_parameter"])
def test_unknown_or_inapplicable_keywords_raise_type_error(kwarg):
    with pytest.raises(TypeError, match=kwarg):
        make(**{kwarg: "x"})


def test_unknown_gains_mode_raises_with_the_list_of_modes():
    with pytest.raises(ValueError) as excinfo:
        make(gains="adaptive")
    assert str(excinfo.value) == (
        "gains must be one of ['fixed', 'variable_k', 'variable_kd', 'variable_full'], got 'adaptive'"
    )


def test_inverted_gain_bounds_raise_with_the_exact_message():
    with pytest.raises(InvalidGainsError) as excinfo:
        make(gain_bounds={"K": (3000.0, 10.0)})
    assert str(excinfo.value) == "gain_bounds['K'] low must not exceed high, got low=3000 > high=10 on axis 0"


def test_fixed_gains_and_bounds_keep_defaults_for_missing_keys():
    env = make(gains="fixed", fixed_gains={"K": 1234.0}, gain_bounds={"M": (0.2, 2.0)}).unwrapped
    assert env.layout.fixed.K[0] == 1234.0
    assert env.layout.fixed.damping_ratio[0] == DEFAULT_FIXED_GAINS.damping_ratio[0]
    assert env.layout.fixed.M[0] == DEFAULT_FIXED_GAINS.M[0]
    assert tuple(env.layout.bounds.M[0]) == (0.2,) and env.layout.bounds.K[1][0] == 3000.0
    _, info = env.reset(seed=0)
    assert info["K"][0] == 1234.0
    _, _, _, _, info = env.step(np.zeros(1, np.float32))
    assert info["B"][0] == pytest.approx(2 * 1.0 * np.sqrt(1234.0 * DEFAULT_FIXED_GAINS.M[0]))


def test_task_parameter_validation():
    with pytest.raises(ValueError, match="physics_freq must be a multiple of control_freq"):
        UnitMassEnv(control_freq=30.0)
    with pytest.raises(ValueError, match="force_band must lie below force_limit"):
        UnitMassEnv(force_band=(8.0, 30.0))
    with pytest.raises(ValueError, match="wall_stiffness must be positive"):
        UnitMassEnv(wall_stiffness=0.0)
    env = UnitMassEnv(control_freq=10.0, physics_freq=1000.0)
    assert env.n_substeps == 100 and env.metadata["render_fps"] == 10.0
    assert UnitMassEnv.metadata["render_fps"] == 20  # the class's metadata is not mutated


# -- seeding and determinism ---------------------------------------------------------------------------------
def test_same_seed_gives_identical_rollouts():
    actions = random_actions(80, 3, seed=1)
    envs = [make(), make()]
    trajectories = []
    for env in envs:
        obs, info = env.reset(seed=123)
        steps = [(obs, info)]
        for action in actions:
            obs, reward, terminated, truncated, info = env.step(action)
            steps.append((obs, reward, terminated, truncated, info))
            if terminated or truncated:
                obs, info = env.reset()
                steps.append((obs, info))
        trajectories.append(steps)
    assert len(trajectories[0]) == len(trajectories[1])
    for a, b in zip(*trajectories, strict=True):
        assert all(same(x, y) for x, y in zip(a, b, strict=True))


def test_different_seeds_give_different_initial_states():
    env = make()
    initial = [env.reset(seed=seed) for seed in range(5)]
    observations = {tuple(obs) for obs, _ in initial}
    surfaces = {info["surface_position"] for _, info in initial}
    assert len(observations) == 5 and len(surfaces) == 5
    assert len({float(info["q"][0]) for _, info in initial}) == 5
    for _, info in initial:
        assert 0.08 <= info["surface_position"] <= 0.12


def test_reset_without_seed_continues_the_generator_and_reset_options_pin_the_surface():
    env = make()
    first, _ = env.reset(seed=7)
    second, _ = env.reset()
    assert not np.array_equal(first, second)
    obs, info = env.reset(seed=7, options={"surface_position": 0.2, "surface_estimate": 0.19})
    assert info["surface_position"] == 0.2 and obs[OBS["surface_estimate"]] == np.float32(0.19)
    with pytest.raises(ValueError) as excinfo:
        env.reset(options={"wall": 1.0})
    assert str(excinfo.value) == (
        "reset options has unknown keys ['wall']; valid keys are ['surface_estimate', 'surface_position']"
    )


# -- episode end ---------------------------------------------------------------------------------------------
def test_time_limit_truncates_and_never_terminates():
    env = make()
    env.reset(seed=0)
    hold = np.zeros(3, np.float32)  # stay at the start: no contact, so nothing can terminate
    for step in range(1, 61):
        _, _, terminated, truncated, info = env.step(hold)
        assert not terminated
        assert truncated == (step == 60)
    assert not info["is_success"] and not info["sim_unstable"]


def test_exceeding_the_force_limit_terminates_with_the_penalty():
    env = make(gains="fixed", fixed_gains={"K": 3000.0})
    env.reset(seed=0, options={"surface_position": 0.05})
    for _ in range(20):
        _, reward, terminated, truncated, info = env.step(np.ones(1, np.float32))
        if terminated:
            break
    assert terminated and not truncated
    assert reward < -9.0
    assert info["contact_force_max"] > 25.0
    assert info["reward/over_limit"] == -10.0 and not info["is_success"]
    env = make(gains="fixed", fixed_gains={"K": 3000.0}, terminate_on_force_limit=False)
    env.reset(seed=0, options={"surface_position": 0.05})
    outcomes = [env.step(np.ones(1, np.float32)) for _ in range(20)]
    assert not any(o[2] for o in outcomes) and min(o[4]["reward/over_limit"] for o in outcomes) == -10.0


def test_divergent_gains_end_the_episode_as_sim_unstable_without_raising():
    # K* = 1e9 N/m on M* = 0.1 kg at 500 Hz: omega dt = 200, far past semi-implicit Euler's stability limit.
    env = make(gains="fixed", fixed_gains={"K": 1e9, "damping_ratio": 0.0, "M": 0.1})
    env.reset(seed=0, options={"surface_position": 5.0})  # far away: only the instability can end the episode
    for _ in range(10):
        obs, reward, terminated, truncated, info = env.step(np.ones(1, np.float32))
        if terminated:
            break
    assert terminated and not truncated and info["sim_unstable"]
    assert np.isfinite(obs).all() and math.isfinite(reward)
    assert np.isfinite(info["q"]).all() and np.isfinite(info["tau_cmd"]).all()
    assert info["reward/over_limit"] == -10.0 and not info["is_success"]


# -- rewards and info ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("mode", GAINS_MODES)
def test_reward_is_exactly_the_sum_of_its_named_terms(mode):
    env = make(gains=mode, surface_range=(0.02, 0.04))  # a near wall: random actions also hit it too hard
    env.reset(seed=3)
    names = ("force", "progress", "over_limit", "action_rate", "diverged")
    seen = dict.fromkeys(names[:-1], False)  # "diverged" only acts on a diverged step (test_divergence_penalty)
    for action in random_actions(300, ACTION_SIZE[mode], seed=4):
        _, reward, terminated, truncated, info = env.step(action)
        terms = [info[f"reward/{name}"] for name in names]
        assert reward == sum(terms)  # exact, in info's order
        assert [k for k in info if k.startswith("reward/")] == [f"reward/{n}" for n in names]
        for name, value in zip(names[:-1], terms, strict=False):
            seen[name] |= value != 0.0
        if terminated or truncated:
            env.reset()
    assert all(seen.values()), seen  # every term was exercised


def test_info_carries_the_contract_keys_with_their_shapes():
    env = make(gains="variable_full")
    _, info = env.reset(seed=0)
    for key in ("q", "qd", "K", "B", "M", "tau_cmd"):
        assert info[key].shape == (1,)
    action = np.array([0.5, 0.2, -0.4, 0.3], np.float32)
    _, _, _, _, info = env.step(action)
    values = env.unwrapped.layout.decode(action).values
    assert info["K"][0] == values["K"][0] and info["M"][0] == values["M"][0]
    assert info["B"][0] == pytest.approx(2 * values["damping_ratio"][0] * np.sqrt(values["K"][0] * values["M"][0]))
    for key in ("is_success", "sim_unstable"):
        assert isinstance(info[key], bool)
    for key in ("contact_force", "contact_force_max", "virtual_position", "surface_position", "hold_time"):
        assert isinstance(info[key], float)
    assert info["virtual_position"] == pytest.approx(info["q"][0], abs=0.02)


def test_observation_reports_state_goal_gains_time_and_estimate():
    env = make(gains="variable_kd")
    obs, info = env.reset(seed=5)
    assert obs[OBS["position"]] == np.float32(info["q"][0])
    assert obs[OBS["goal"]] == obs[OBS["position"]] and obs[OBS["goal_velocity"]] == 0.0  # the goal rests at the body
    assert obs[OBS["time"]] == 0.0
    assert obs[OBS["surface_estimate"]] == np.float32(env.unwrapped.state["surface_estimate"])
    obs, *_ = env.step(np.array([1.0, 1.0, -1.0], np.float32))
    assert obs[OBS["goal"]] == pytest.approx(float(info["q"][0]) + 0.02, abs=1e-7)
    assert obs[OBS["goal_velocity"]] == pytest.approx(0.02 / 0.05)
    gains = obs[OBSERVATION_LAYOUT["gains"]]
    np.testing.assert_allclose(gains, [1.0, -1.0, -1.0], atol=1e-6)  # K at high, zeta at low, M held at 0.1
    assert obs[OBS["time"]] == pytest.approx(0.05 / 3.0)


# -- bad actions ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("action", "error", "message"),
    [
        (np.array([np.nan, 0.0, 0.0], np.float32), NonFiniteError, "action must be finite, got NaN or inf"),
        (np.array([0.0, np.inf, 0.0], np.float32), NonFiniteError, "action must be finite, got NaN or inf"),
        (np.array([0.0, 0.0, -np.inf]), NonFiniteError, "action must be finite, got NaN or inf"),
        (np.zeros(2, np.float32), ShapeError, "action must have shape (3,), got (2,)"),
        (np.zeros((1, 3), np.float32), ShapeError, "action must have shape (3,), got (1, 3)"),
    ],
)
def test_bad_actions_raise_and_leave_the_env_exactly_as_it_was(action, error, message):
    env = make()
    env.reset(seed=11)
    for good in random_actions(5, 3, seed=2):
        env.step(good)
    unwrapped = env.unwrapped
    before = pickle.dumps(unwrapped)
    assert pickle.dumps(unwrapped) == before  # the snapshot is a faithful full-state comparison
    for target in (unwrapped, env):
        with pytest.raises(error) as excinfo:
            target.step(action)
        assert str(excinfo.value) == message
        assert pickle.dumps(unwrapped) == before
    reference = make()
    reference.reset(seed=11)
    for good in random_actions(5, 3, seed=2):
        reference.step(good)
    follow = np.array([0.3, -0.2, 0.1], np.float32)
    assert same(env.step(follow), reference.step(follow))  # the time limit counter did not move either


def test_out_of_range_finite_actions_are_clipped():
    wild, clipped = make(), make()
    wild.reset(seed=2)
    clipped.reset(seed=2)
    for action in random_actions(30, 3, seed=3, scale=4.0):
        assert same(wild.step(action), clipped.step(np.clip(action, -1.0, 1.0)))


# -- pickling and vectorisation ------------------------------------------------------------------------------
def test_pickled_env_continues_exactly_like_the_original():
    env = make(gains="variable_full", force_noise=0.2)
    env.reset(seed=9)
    actions = random_actions(40, 4, seed=5)
    for action in actions[:10]:
        env.step(action)
    copy = pickle.loads(pickle.dumps(env))
    for action in actions[10:]:
        a, b = env.step(action), copy.step(action)
        assert same(a, b)
        if a[2] or a[3]:
            assert same(env.reset(), copy.reset())
    raw = pickle.loads(pickle.dumps(env.unwrapped))
    assert same(raw.step(actions[0]), env.unwrapped.step(actions[0]))


def test_async_vector_env_runs_two_copies():
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="async")
    try:
        obs, _ = envs.reset(seed=[0, 1])
        assert obs.shape == (2, 11) and obs.dtype == np.float32
        assert not np.array_equal(obs[0], obs[1])  # the two envs' first observations
        for _ in range(70):  # across the time limit: autoreset
            obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
        assert rewards.shape == (2,) and terminated.dtype == bool and truncated.shape == (2,)
        assert "reward/force" in infos and "is_success" in infos
    finally:
        envs.close()


# -- the seed's closed loop inside the env -------------------------------------------------------------------
def test_seed_closed_loop_holds_at_every_physics_step_in_free_space_and_in_contact():
    env = make(gains="variable_full", terminate_on_force_limit=False)
    unwrapped = env.unwrapped
    unwrapped.record_substeps = True
    env.reset(seed=4, options={"surface_position": 0.06})
    unwrapped.set_external_wrench([1.5, 0, 0, 0, 0, 0])  # a push, also fed back exactly
    actions = np.column_stack([np.r_[np.ones(6), 0.3 * np.ones(14)], random_actions(20, 3, seed=8, scale=0.8)]).astype(
        np.float32
    )
    checked, in_contact = 0, 0
    for action in actions:
        _, _, terminated, _, info = env.step(action)
        samples = unwrapped.substeps
        assert len(samples) == unwrapped.n_substeps
        for s in samples:
            target = s.target
            lhs = (
                s.M * (target.acceleration[0] - s.qdd)
                + s.B * (target.velocity[0] - s.qd)
                + s.K * (target.position[0] - s.q)
            )
            scale = max(1.0, abs(s.tau_ext[0]), abs(s.K * (target.position[0] - s.q)), abs(s.M * s.qdd))
            assert abs(lhs - s.tau_ext[0]) <= CLOSED_LOOP_TOL * scale
            checked += 1
            in_contact += s.tau_ext[0] > 0
        assert samples[-1].K == info["K"][0] and samples[-1].B == info["B"][0] and samples[-1].M == info["M"][0]
        if terminated:
            break
    assert checked >= 200 and in_contact >= 50


def test_virtual_trajectory_is_joint_segments_c1_cubic():
    env = make(gains="fixed")
    unwrapped = env.unwrapped
    unwrapped.record_substeps = True
    env.reset(seed=1)
    for increment in (0.7, 0.7, -0.4, 0.0, 1.0):
        start, start_velocity = unwrapped.state["goal"], unwrapped.state["goal_velocity"]
        env.step(np.array([increment], np.float32))
        goal = unwrapped.state["goal"]
        assert goal == pytest.approx(start + increment * unwrapped.max_increment, rel=1e-6)
        assert unwrapped.state["goal_velocity"] == pytest.approx((goal - start) / unwrapped.control_period)
        segment = JointSegment(
            np.array([start]), np.array([goal]), unwrapped.control_period, np.array([start_velocity])
        )
        knots = np.abs([start, start_velocity, goal, unwrapped.state["goal_velocity"]])
        for i, sample in enumerate(unwrapped.substeps):
            expected = segment.sample(i * unwrapped.dt)
            # Each of q*, qd*, qdd* is a sum of four products: evaluated in another order (the env writes it
            # out elementwise, JointSegment multiplies matrices), it may differ by a few ulps of the largest
            # product, which near a zero crossing of qdd* is far above an ulp of the result.
            bounds = 4 * np.finfo(float).eps * (np.abs(unwrapped._weights[i]) @ knots)
            for got, want, bound in zip(sample.target, expected, bounds, strict=True):
                np.testing.assert_allclose(got, want, rtol=1e-12, atol=bound)


def test_virtual_goal_is_clipped_to_its_range():
    env = make(gains="fixed", terminate_on_force_limit=False)
    env.reset(seed=0, options={"surface_position": 5.0})
    for _ in range(60):
        env.step(np.ones(1, np.float32))
    assert env.unwrapped.state["goal"] == VIRTUAL_RANGE[1]


def test_a_push_moves_the_body_by_f_over_k_in_its_direction():
    stiffness, push = 300.0, 2.0
    env = make(gains="fixed", fixed_gains={"K": stiffness, "damping_ratio": 1.0})
    env.reset(seed=0, options={"surface_position": 0.5})
    start = env.unwrapped.state["q"]
    env.unwrapped.set_external_wrench(np.array([push, 0, 0, 0, 0, 0]))
    for _ in range(30):
        _, _, _, _, info = env.step(np.zeros(1, np.float32))
    assert info["q"][0] - start == pytest.approx(push / stiffness, rel=1e-6)
    env.unwrapped.set_external_wrench(None)
    for _ in range(30):
        _, _, _, _, info = env.step(np.zeros(1, np.float32))
    assert info["q"][0] == pytest.approx(start, abs=1e-9)
    with pytest.raises(ValueError, match="wrench must act along x only"):
        env.unwrapped.set_external_wrench([1.0, 0, 1.0, 0, 0, 0])
    with pytest.raises(ShapeError):
        env.unwrapped.set_external_wrench([1.0])


def test_pressing_on_the_wall_gives_the_series_spring_force():
    stiffness = 500.0
    env = make(gains="fixed", fixed_gains={"K": stiffness, "damping_ratio": 1.0})
    env.reset(seed=0, options={"surface_position": 0.1})
    start = env.unwrapped.state["q"]
    steps = round((0.12 - start) / env.unwrapped.max_increment, 6)
    for _ in range(int(steps)):
        env.step(np.ones(1, np.float32))
    env.step(np.array([(steps - int(steps))], np.float32))
    for _ in range(20):
        _, _, _, _, info = env.step(np.zeros(1, np.float32))
    series = 1.0 / (1.0 / stiffness + 1.0 / env.unwrapped.wall_stiffness)
    assert info["contact_force"] == pytest.approx(series * (0.12 - 0.1), rel=1e-6)
    assert info["is_success"] and info["hold_time"] >= 0.5


# -- the task's design claims --------------------------------------------------------------------------------
SEEDS = range(1000, 1012)


def test_stiff_fixed_gains_overshoot_the_force_when_they_enter_fast():
    result = evaluate(make(gains="fixed", fixed_gains={"K": 3000.0}), fixed_gain_press, SEEDS, creep=0.02)
    assert result["over_limit"] >= 0.4


@pytest.mark.slow  # over a second of CPU: the slow tier (make test-all)
def test_compliant_fixed_gains_are_slow_or_miss_the_band():
    slow = evaluate(make(gains="fixed", fixed_gains={"K": 30.0}), fixed_gain_press, SEEDS, creep=0.01)
    assert slow["over_limit"] == 0.0 and slow["first_in_band"] >= 25
    fast = evaluate(make(gains="fixed", fixed_gains={"K": 30.0}), fixed_gain_press, SEEDS, creep=0.02)
    assert fast["success"] == 0.0  # entering as fast as the schedule, it chatters on the wall
    # K = 10 N/m needs the goal 0.8 m past the surface for 8 N: beyond the virtual range
    miss = evaluate(make(gains="fixed", fixed_gains={"K": 10.0}), fixed_gain_press, SEEDS, creep=0.01)
    assert miss["success"] == 0.0 and miss["first_in_band"] == math.inf


@pytest.mark.slow  # over a second of CPU: the slow tier (make test-all)
def test_a_gain_schedule_enters_fast_and_holds_the_band():
    env = make()
    schedule = evaluate(env, gain_schedule, SEEDS)
    assert schedule["success"] == 1.0 and schedule["over_limit"] == 0.0 and schedule["first_in_band"] <= 10
    stiff = evaluate(make(gains="fixed", fixed_gains={"K": 3000.0}), fixed_gain_press, SEEDS, creep=0.02)
    compliant = evaluate(make(gains="fixed", fixed_gains={"K": 30.0}), fixed_gain_press, SEEDS, creep=0.02)
    env.action_space.seed(0)
    random = evaluate(env, None, SEEDS)
    assert schedule["return"] > max(stiff["return"], compliant["return"]) + 10 > random["return"] + 10
