"""Physics fingerprint: seeded rollouts of every registered id and gains mode against stored reference data.

Each case builds one env through ``gym.make``, resets it with a fixed seed and takes :data:`STEPS` policy steps of
actions drawn from a seeded ``numpy`` Generator, recording the observations (the reset's included), rewards,
``terminated``/``truncated``, every numeric ``info`` entry and, for the arm envs, MuJoCo's integration state at the
end. The reference (``tests/data/fingerprint.npz``) was generated on main at 737b34c, before the speed work of
issue 25; any change to the physics, the law, the sensor path or the task terms shows here.

The comparison is exact (:data:`TOLERANCE` = 0). The issue allows up to 1e-12 only where a reordering of
floating-point sums is unavoidable; raising :data:`TOLERANCE` to that is the one permitted loosening, and must say why.

Regenerate the reference ONLY for an intended change of the physics (and say so in the commit)::

    PYTHONPATH=<parent of impedance_gym> python tests/test_fingerprint.py --regenerate      # every case
    PYTHONPATH=<parent of impedance_gym> python tests/test_fingerprint.py --add-missing     # new cases only

``--add-missing`` records cases the reference lacks (a newly registered id) and leaves the others untouched.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import impedance_gym  # noqa: F401  (registers the ids)
from impedance_gym.envs import ENVIRONMENTS
from impedance_gym.envs.action_space import GAINS_MODES
from impedance_gym.envs.feedback import SensorRealism

REFERENCE = Path(__file__).parent / "data" / "fingerprint.npz"
STEPS = 8
"""Policy steps per case (200 physics steps at 20 Hz / 500 Hz)."""
RESET_SEED = 11
ACTION_SEED = 2025
TOLERANCE = 0.0
"""Largest absolute difference allowed on float64 quantities: 0, bit-identical. Issue 25 allows at most 1e-12, and
only where a reordering of floating-point sums is unavoidable; with a nonzero value the float32 observations may
also differ by one float32 rounding step."""

# Cases beyond the (id, gains mode) grid: the pinocchio model portion, the F/T sensor with every imperfection (noise
# drawn from the env's generator, bias, low-pass filter, delay), ideal feedback and the joint-space law.
EXTRA_CASES: dict[str, tuple[str, dict[str, Any]]] = {
    "pinocchio": ("impedance_gym/PegInHole-v1", {"model": "pinocchio", "gains": "variable_full"}),
    "ft_sensor": (
        "impedance_gym/Wipe-v0",
        {
            "ext_force_source": "ft_sensor",
            "sensor": SensorRealism(noise_std=0.3, bias=0.05, cutoff_hz=80.0, delay_steps=2),
            "gains": "variable_kd",
        },
    ),
    "ideal": ("impedance_gym/Door-v0", {"ext_force_source": "ideal", "gains": "variable_k"}),
    "joint": ("impedance_gym/Reach-v0", {"space": "joint", "gains": "variable_full"}),
}


def grid_cases() -> dict[str, tuple[str, dict[str, Any]]]:
    """``name -> (id, gym.make kwargs)``: every registered id in every gains mode."""
    return {f"{row.id}|{mode}": (row.id, {"gains": mode}) for row in ENVIRONMENTS for mode in GAINS_MODES}


def all_cases() -> dict[str, tuple[str, dict[str, Any]]]:
    return {**grid_cases(), **EXTRA_CASES}


def fast_case_names() -> list[str]:
    """The fast tier's subset: each id in one gains mode (the modes rotate over the ids, so each appears) and the
    extra cases; the rest of the grid is marked slow."""
    names = [f"{row.id}|{GAINS_MODES[i % len(GAINS_MODES)]}" for i, row in enumerate(ENVIRONMENTS)]
    return names + list(EXTRA_CASES)


def _numeric(value: Any) -> np.ndarray | None:
    """``value`` as a flat float64 array if it is a number, a bool or a numeric array, else None."""
    if isinstance(value, (bool, int, float, np.bool_, np.integer, np.floating)):
        return np.array([value], dtype=np.float64)
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        return value.astype(np.float64).ravel()
    return None


def _info_record(frame: int, info: dict[str, Any], keys: list[str], values: list[np.ndarray]) -> None:
    for key in sorted(info):
        array = _numeric(info[key])
        if array is not None:
            keys.append(f"{frame}:{key}:{array.size}")
            values.append(array)


def rollout(env_id: str, kwargs: dict[str, Any]) -> dict[str, np.ndarray]:
    """One case's record: ``obs`` (STEPS + 1, n) float32, ``reward``, ``terminated``, ``truncated`` (STEPS,),
    ``info_keys`` ("frame:key:size" strings) with ``info_values`` (their float64 values, concatenated) and, for the
    arm envs, ``state`` (MuJoCo's mjSTATE_INTEGRATION after the last step)."""
    env = gym.make(env_id, **kwargs)
    try:
        obs, info = env.reset(seed=RESET_SEED)
        rng = np.random.default_rng(ACTION_SEED)
        low, high = env.action_space.low, env.action_space.high
        observations, rewards, terminated, truncated = [obs], [], [], []
        keys: list[str] = []
        values: list[np.ndarray] = []
        _info_record(0, info, keys, values)
        for frame in range(1, STEPS + 1):
            action = low + (high - low) * rng.random(env.action_space.shape)
            obs, reward, term, trunc, info = env.step(action)
            observations.append(obs)
            rewards.append(reward)
            terminated.append(term)
            truncated.append(trunc)
            _info_record(frame, info, keys, values)
            if term or trunc:
                break
        record = {
            "obs": np.asarray(observations),
            "reward": np.asarray(rewards, dtype=np.float64),
            "terminated": np.asarray(terminated, dtype=bool),
            "truncated": np.asarray(truncated, dtype=bool),
            "info_keys": np.asarray(keys),
            "info_values": np.concatenate(values) if values else np.zeros(0),
        }
        base = env.unwrapped
        if isinstance(getattr(base, "data", None), mujoco.MjData):
            spec = mujoco.mjtState.mjSTATE_INTEGRATION
            state = np.empty(mujoco.mj_stateSize(base.model, spec))
            mujoco.mj_getState(base.model, base.data, state, spec)
            record["state"] = state
        return record
    finally:
        env.close()


def load_reference() -> dict[str, dict[str, np.ndarray]]:
    """The stored records, ``case name -> record``."""
    with np.load(REFERENCE) as stored:
        cases: dict[str, dict[str, np.ndarray]] = {}
        for key in stored.files:
            name, field = key.rsplit("/", 1)
            cases.setdefault(name, {})[field] = stored[key]
    return cases


def save_reference(cases: dict[str, dict[str, np.ndarray]]) -> None:
    REFERENCE.parent.mkdir(parents=True, exist_ok=True)
    flat = {f"{name}/{field}": value for name, record in cases.items() for field, value in record.items()}
    np.savez_compressed(REFERENCE, **flat)


def _close(name: str, what: str, actual: np.ndarray, expected: np.ndarray, float32: bool = False) -> None:
    if actual.shape != expected.shape:
        raise AssertionError(f"{name}: {what} has shape {actual.shape}, the reference {expected.shape}")
    if TOLERANCE == 0.0 or expected.dtype == bool:
        if not np.array_equal(actual, expected, equal_nan=True):
            diff = np.abs(actual.astype(np.float64) - expected.astype(np.float64))
            where = np.unravel_index(int(np.nanargmax(diff)), diff.shape) if diff.size else ()
            raise AssertionError(
                f"{name}: {what} differs from the reference (bit-identical required): largest difference "
                f"{np.nanmax(diff):.3e} at index {where}"
            )
        return
    allowed = TOLERANCE + (np.spacing(np.abs(expected)).astype(np.float64) if float32 else 0.0)
    diff = np.abs(actual.astype(np.float64) - expected.astype(np.float64))
    if not (np.isnan(actual) == np.isnan(expected)).all() or (diff > allowed).any():
        raise AssertionError(f"{name}: {what} differs from the reference by {np.nanmax(diff):.3e} > {TOLERANCE:g}")


def compare(name: str, actual: dict[str, np.ndarray], expected: dict[str, np.ndarray]) -> None:
    """Raise AssertionError naming the first quantity of ``actual`` that differs from ``expected``."""
    for field in ("terminated", "truncated", "reward"):
        _close(name, field, actual[field], expected[field])
    _close(name, "obs", actual["obs"], expected["obs"], float32=True)
    # info: the reference's keys must all be there (keys added since are not compared).
    offsets, start = {}, 0
    for key in actual["info_keys"].tolist():
        size = int(key.rsplit(":", 1)[1])
        offsets[key] = (start, start + size)
        start += size
    start = 0
    for key in expected["info_keys"].tolist():
        size = int(key.rsplit(":", 1)[1])
        if key not in offsets:
            raise AssertionError(f"{name}: info entry {key!r} (frame:key:size) of the reference is missing")
        a, b = offsets[key]
        _close(name, f"info {key}", actual["info_values"][a:b], expected["info_values"][start : start + size])
        start += size
    if "state" in expected:
        _close(name, "MuJoCo state after the last step", actual["state"], expected["state"])


@pytest.fixture(scope="module")
def reference() -> dict[str, dict[str, np.ndarray]]:
    return load_reference()


def _params() -> list:
    fast = set(fast_case_names())
    return [pytest.param(name, marks=() if name in fast else pytest.mark.slow, id=name) for name in all_cases()]


@pytest.mark.parametrize("name", _params())
def test_seeded_rollout_matches_the_reference(name, reference):
    if name not in reference:
        pytest.fail(f"no reference for {name}: record it with `python tests/test_fingerprint.py --add-missing`")
    env_id, kwargs = all_cases()[name]
    compare(name, rollout(env_id, kwargs), reference[name])


def test_the_reference_covers_every_registered_id_and_gains_mode(reference):
    assert set(all_cases()) <= set(reference), sorted(set(all_cases()) - set(reference))
    for name, record in reference.items():
        assert record["obs"].shape[0] == STEPS + 1 or record["terminated"][-1] or record["truncated"][-1], name


@pytest.mark.parametrize("field", ["obs", "reward", "info_values", "state"])
def test_the_comparison_catches_a_one_ulp_change(reference, field):
    name = "impedance_gym/Door-v0|variable_kd"
    expected = reference[name]
    changed = {key: value.copy() for key, value in expected.items()}
    flat = changed[field].reshape(-1)
    flat[len(flat) // 2] = np.nextafter(flat[len(flat) // 2], flat.dtype.type(np.inf))  # float32 stays float32
    compare(name, {key: value.copy() for key, value in expected.items()}, expected)  # itself: passes
    with pytest.raises(AssertionError, match="differs from the reference"):
        compare(name, changed, expected)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--regenerate", action="store_true", help="re-record every case (intended physics changes only)")
    group.add_argument("--add-missing", action="store_true", help="record only the cases the reference lacks")
    args = parser.parse_args(argv)
    cases = load_reference() if args.add_missing and REFERENCE.exists() else {}
    if args.regenerate:
        print("WARNING: regenerating the physics fingerprint. Do this only for an intended change of the physics, "
              "and say so in the commit.", file=sys.stderr)  # fmt: skip
    for name, (env_id, kwargs) in all_cases().items():
        if name not in cases:
            cases[name] = rollout(env_id, kwargs)
            print(f"recorded {name}", file=sys.stderr)
    save_reference(cases)
    print(f"wrote {REFERENCE} ({REFERENCE.stat().st_size} bytes, {len(cases)} cases)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
