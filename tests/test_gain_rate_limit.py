"""Gain rate limits (GainRateLimit, the gain_rate_limit env argument) and the documented per-robot gain limits."""

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import impedance_gym  # noqa: F401
from impedance_gym.control import InvalidGainsError, NonFiniteError, ShapeError
from impedance_gym.envs.action_space import (
    DEFAULT_GAIN_RATE_LIMIT,
    GAIN_KEYS,
    ActionLayout,
    FixedGains,
    GainBounds,
    GainRateLimit,
)

DOC = Path(__file__).resolve().parents[1] / "docs" / "stability.md"
TOL = 1e-12
BOUNDS = GainBounds(dim=2, K=(10.0, 3000.0), damping_ratio=(0.3, 2.0), M=(0.1, 10.0))
FIXED = FixedGains(dim=2, K=300.0, damping_ratio=1.0, M=1.0)


def in_force(info):
    """Per-axis K*, zeta, M* of a step's info (zeta from B = 2 zeta sqrt(K M))."""
    k, b, m = (np.asarray(info[key], dtype=np.float64) for key in ("K", "B", "M"))
    return {"K": k, "damping_ratio": b / (2.0 * np.sqrt(k * m)), "M": m}


def assert_within_rate(old, new, rate, keys=GAIN_KEYS):
    for key in keys:
        limit = rate[key]
        if limit is None:
            continue
        if key == "damping_ratio":
            change = np.abs(new[key] - old[key])
        else:
            change = np.abs(np.log(new[key] / old[key]))
        assert (change <= np.asarray(limit) * (1 + 1e-9) + TOL).all(), (key, old[key], new[key], limit)


# -- the pure limit --------------------------------------------------------------------------------
unit = st.floats(-3.0, 3.0)  # beyond [-1, 1] too: clipped
rates = st.floats(0.01, 3.0)


@settings(max_examples=200, deadline=None)
@given(
    actions=st.lists(st.lists(unit, min_size=8, max_size=8), min_size=1, max_size=12),
    rate_k=rates,
    rate_z=rates,
    rate_m=rates,
    start=st.tuples(st.floats(10.0, 3000.0), st.floats(0.3, 2.0), st.floats(0.1, 10.0)),
)
def test_limit_holds_exactly_and_moves_towards_the_request(actions, rate_k, rate_z, rate_m, start):
    rate = GainRateLimit(2, K=rate_k, damping_ratio=rate_z, M=[rate_m, 2 * rate_m])
    lay = ActionLayout(2, BOUNDS, FIXED, "variable_full", rate)
    unlimited = ActionLayout(2, BOUNDS, FIXED, "variable_full")
    previous = {key: np.full(2, value) for key, value in zip(GAIN_KEYS, start, strict=True)}
    for action in actions:
        values = lay.gain_values(action, previous)
        requested = unlimited.gain_values(action)
        assert_within_rate(previous, values, {"K": rate_k, "damping_ratio": rate_z, "M": [rate_m, 2 * rate_m]})
        for key in GAIN_KEYS:  # between the old value and the request; the request itself when it is near
            low = np.minimum(previous[key], requested[key]) - TOL
            high = np.maximum(previous[key], requested[key]) + TOL
            assert ((values[key] >= low) & (values[key] <= high)).all()
        near = np.abs(np.log(requested["K"] / previous["K"])) <= rate_k * (1 - 1e-9)  # not at the edge
        np.testing.assert_array_equal(values["K"][near], requested["K"][near])
        decoded = lay.decode(action, previous)
        np.testing.assert_allclose(np.diag(decoded.gains.stiffness), values["K"], rtol=1e-15)
        previous = values


def test_no_previous_or_no_limit_decodes_as_before_and_fixed_gains_are_never_limited():
    rate = GainRateLimit(2, K=0.1, damping_ratio=0.1, M=0.1)
    action = np.ones(8)
    previous = {"K": np.full(2, 20.0), "damping_ratio": np.full(2, 0.5), "M": np.full(2, 0.2)}
    free = ActionLayout(2, BOUNDS, FIXED, "variable_full").gain_values(action)
    for key, value in ActionLayout(2, BOUNDS, FIXED, "variable_full", rate).gain_values(action).items():
        np.testing.assert_array_equal(value, free[key])  # no previous: nothing to limit from
    limited = ActionLayout(2, BOUNDS, FIXED, "variable_k", rate).gain_values(np.ones(4), previous)
    assert limited["K"] == pytest.approx(20.0 * math.exp(0.1))
    np.testing.assert_array_equal(limited["M"], FIXED.M)  # held at the fixed gains, not rate-limited
    np.testing.assert_array_equal(limited["damping_ratio"], FIXED.damping_ratio)
    zero = {**previous, "K": np.zeros(2), "damping_ratio": np.full(2, np.inf)}  # a fixed K* = 0 in force
    rises = ActionLayout(2, BOUNDS, FIXED, "variable_kd", rate).gain_values(np.ones(6), zero)
    assert rises["K"] == pytest.approx(10.0 * math.exp(0.1))  # from the bound's low
    assert rises["damping_ratio"] == pytest.approx(2.0)  # no finite zeta in force: nothing to limit from


@pytest.mark.parametrize(
    ("spec", "error", "message"),
    [
        ({"K": -0.1}, InvalidGainsError, r"^gain_rate_limit\['K'\] must be positive, got -0.1 on axis 0$"),
        ({"M": [0.5, 0.0]}, InvalidGainsError, r"^gain_rate_limit\['M'\] must be positive, got 0 on axis 1$"),
        ({"damping_ratio": float("nan")}, NonFiniteError, r"^gain_rate_limit\['damping_ratio'\] must be finite"),
        ({"K": float("inf")}, NonFiniteError, r"^gain_rate_limit\['K'\] must be finite, got NaN or inf$"),
        ({"K": [0.1, 0.2, 0.3]}, ShapeError, r"^gain_rate_limit\['K'\] must have shape \(2,\), got \(3,\)$"),
        ({"B": 0.1}, InvalidGainsError, r"^gain_rate_limit has unknown keys \['B'\]; valid keys are"),
        (0.5, InvalidGainsError, r"^gain_rate_limit must be a dict with keys"),
    ],
)
def test_bad_limits_raise_typed_errors(spec, error, message):
    with pytest.raises(error, match=message):
        GainRateLimit.from_mapping(spec, 2)
    assert issubclass(error, ValueError)


def test_from_mapping_keeps_defaults_for_missing_keys_and_none_disables():
    assert GainRateLimit.from_mapping(None, 2, DEFAULT_GAIN_RATE_LIMIT) is None
    limit = GainRateLimit.from_mapping({"K": 0.2, "M": None}, 2, DEFAULT_GAIN_RATE_LIMIT)
    np.testing.assert_array_equal(limit.K, [0.2, 0.2])
    np.testing.assert_array_equal(limit.damping_ratio, [0.5, 0.5])
    assert limit.M is None
    with pytest.raises(ShapeError, match=r"gain rate limit must have shape \(2,\), got \(3,\)"):
        ActionLayout(2, BOUNDS, FIXED, "variable_k", GainRateLimit(3, K=0.1))


# -- in the envs: what info reports is what is in force, and within the limit ---------------------
def adversarial_actions(layout, steps, rng):
    """Bang-bang gains (every gain at -1 or +1, flipping each step), then random extremes."""
    actions = []
    for step in range(steps):
        action = np.zeros(layout.size)
        for key in ("stiffness", "damping_ratio", "inertia"):
            if key in layout.slices:
                action[layout.slices[key]] = 1.0 if step % 2 == 0 else -1.0
                if step >= steps // 2:
                    action[layout.slices[key]] = rng.choice([-5.0, 1.0, 5.0], layout.gain_dim)
        actions.append(action)
    return actions


def run_limited(env, steps=12):
    layout = env.unwrapped.layout
    rate = {key: getattr(layout.rate_limit, key) for key in GAIN_KEYS}
    _, info = env.reset(seed=0)
    previous = in_force(info) if "B" in info else None
    for action in adversarial_actions(layout, steps, np.random.default_rng(0)):
        *_, terminated, _, info = env.step(action)
        assert not terminated
        now = in_force(info)
        if previous is not None:
            assert_within_rate(previous, now, rate, layout.variable_gains)
        previous = now
    return previous


def test_unit_mass_rate_limit_holds_on_the_reported_gains():
    env = gym.make("impedance_gym/UnitMass-v0", gains="variable_full",
                   gain_rate_limit={"K": 0.3, "damping_ratio": 0.2, "M": 0.4})  # fmt: skip
    assert gym.make("impedance_gym/UnitMass-v0").unwrapped.layout.rate_limit is None  # off by default
    env.reset(seed=0)
    fixed = env.unwrapped.layout.fixed
    *_, info = env.step(np.ones(4))
    assert info["K"] == pytest.approx(fixed.K * math.exp(0.3))
    assert info["M"] == pytest.approx(fixed.M * math.exp(0.4))
    run_limited(env)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"gains": "variable_full"},  # Cartesian, the default limit
        {"gains": "variable_full", "passivity": "tank"},  # the tank only scales changes back
        {"gains": "variable_kd", "space": "joint", "gain_rate_limit": {"K": 0.1}},
    ],
)
def test_arm_rate_limit_holds_on_the_reported_gains(kwargs):
    env = gym.make("impedance_gym/Reach-v0", **kwargs)  # no inertia floor in Reach: M* is the policy's
    rate = env.unwrapped.layout.rate_limit
    if "gain_rate_limit" not in kwargs:
        for key in GAIN_KEYS:
            np.testing.assert_array_equal(getattr(rate, key), DEFAULT_GAIN_RATE_LIMIT[key])
    else:
        np.testing.assert_array_equal(rate.K, 0.1)
        np.testing.assert_array_equal(rate.damping_ratio, DEFAULT_GAIN_RATE_LIMIT["damping_ratio"])
    run_limited(env)
    env.close()


def test_arm_env_rejects_bad_rate_limits_with_typed_errors():
    with pytest.raises(InvalidGainsError, match=r"gain_rate_limit\['K'\] must be positive, got -1"):
        gym.make("impedance_gym/Reach-v0", gain_rate_limit={"K": -1.0})
    with pytest.raises(ValueError, match="gain_rate_limit must be a dict, 'default' or None, got 'fast'"):
        gym.make("impedance_gym/Reach-v0", gain_rate_limit="fast")
    with pytest.raises(InvalidGainsError, match=r"gain_bounds\['M'\] low must not exceed high"):
        gym.make("impedance_gym/UnitMass-v0", gain_bounds={"M": (5.0, 1.0)})
    with pytest.raises(TypeError, match="unexpected keyword"):
        gym.make("impedance_gym/Reach-v0", gain_rate_limits={"K": 0.1})
    env = gym.make("impedance_gym/Reach-v0", gain_rate_limit=None)
    assert env.unwrapped.layout.rate_limit is None
    env.close()


# -- the documented limits are the code's ----------------------------------------------------------
def test_documented_defaults_and_panda_row_match_the_code():
    from impedance_gym.envs.gain_limits import decay_table, defaults_table, measure_inertia, robot_table

    text = DOC.read_text()
    assert defaults_table() in text
    panda = measure_inertia("Panda")
    assert decay_table(panda) in text
    panda_row = robot_table([panda]).splitlines()[2]
    assert panda_row in text
    (factor,) = {math.exp(DEFAULT_GAIN_RATE_LIMIT[key]) for key in ("K", "M")}  # one factor for both
    assert factor == pytest.approx(2.0)
    zeta = DEFAULT_GAIN_RATE_LIMIT["damping_ratio"]
    assert f"K* and M* at most doubled or halved, zeta moved at most {zeta:g} per policy step" in text
