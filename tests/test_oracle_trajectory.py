"""The oracle's force-aware trajectory line (issue 27): a trajectory gap is called a trajectory gap, a vibration gap
is called trajectory-proof, and the verdict rule itself. UnitMass only."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from trajectory_gap_task import ENV_ID, card

import impedance_gym  # noqa: F401  (registers the envs)
from impedance_gym.envs import register_task, unregister_task
from impedance_gym.eval.oracle import Grid, OracleError, OracleSettings, gap_verdict, run_oracle, smoke_settings
from impedance_gym.eval.oracle.run import NO_GAP, TRAJECTORY_GAP, TRAJECTORY_PROOF, trajectory_verdict

UNIT_MASS_V1 = "impedance_gym/UnitMass-v1"


def _success(results: dict) -> dict[str, float]:
    summary = pd.DataFrame(results["summary"])
    rows = summary[summary["metric"] == "success"]
    return dict(zip(rows["label"], rows["mean"], strict=True))


def _line(means: dict[str, float], kind: str, results: dict) -> float:
    label = next(c["label"] for c in results["configurations"] if c["kind"] == kind)
    return means[label]


def test_the_verdict_rule() -> None:
    # 20 pairs: the schedule succeeds in all, a fixed line in 4 (a gap) or in 19 (no gap: +5 %, under 20 %).
    gap = gap_verdict("success", [1.0] * 20, [1.0] * 4 + [0.0] * 16, reps=200)
    small = gap_verdict("success", [1.0] * 20, [1.0] * 19 + [0.0], reps=200)
    assert gap.gap and not small.gap
    assert trajectory_verdict(gap, [gap, gap]) == TRAJECTORY_PROOF
    assert trajectory_verdict(gap, [gap, small]) == TRAJECTORY_GAP  # the force-aware fixed line closes it
    assert trajectory_verdict(small, [small, small]) == NO_GAP
    assert trajectory_verdict(small, [gap, gap]) == TRAJECTORY_PROOF  # beats both fixed lines: proof all the same
    assert trajectory_verdict(gap, []) == TRAJECTORY_GAP


def test_the_setting_and_its_check() -> None:
    assert OracleSettings(UNIT_MASS_V1).force_aware is True
    with pytest.raises(OracleError, match=r"^force_aware must be True or False, got 1$"):
        OracleSettings(UNIT_MASS_V1, force_aware=1)


@pytest.mark.slow
def test_a_trajectory_gap_is_called_a_trajectory_gap(tmp_path) -> None:
    # The press plans for 300 N/m (trajectory_gap_task.py): the best fixed K* succeeds in about half the episodes,
    # the hand schedule's force loop in all; the same K* on the guarded, force-regulating trajectory in all too.
    register_task(card())
    try:
        grid = Grid(K={"axis": (100.0, 300.0, 1000.0)}, damping_ratio=(1.0,))
        settings = smoke_settings(ENV_ID, grid=grid, episodes=20, select_episodes=6, search_budget=600, reps=500)
        results = run_oracle(settings, tmp_path)
    finally:
        unregister_task(ENV_ID)
    means = _success(results)
    assert _line(means, "fixed", results) <= 0.7
    assert _line(means, "fixed_traj", results) >= 0.9
    assert results["gap"]["success"]  # the scripted-trajectory gap exists
    assert results["trajectory"]["verdict"]["success"] == TRAJECTORY_GAP
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["trajectory"]["verdict"] == results["trajectory"]["verdict"]
    for name in ("search_fixed_traj.csv", "search_schedule_traj.csv"):
        table = pd.read_csv(tmp_path / name)
        assert table["steps"].sum() >= settings.search_budget  # the same budget as the schedule search
    assert "trajectory gap" in (tmp_path / "report.md").read_text()


@pytest.mark.slow
def test_a_vibration_gap_is_called_trajectory_proof(tmp_path) -> None:
    # UnitMass-v1: 15 Hz vibrations, above the policy's Nyquist rate: free motion needs |Z| >= A / 1 mm, contact a
    # soft spring. No trajectory changes the tracking error A / |Z(w)| (q* does not enter the error's dynamics), so
    # the fixed gains fail on the force-aware trajectory too, and the two-phase schedule's win is trajectory-proof.
    grid = Grid(K={"axis": (300.0, 1000.0, 3000.0)}, damping_ratio=(1.0, 2.0))
    settings = smoke_settings(UNIT_MASS_V1, grid=grid, episodes=16, select_episodes=6, search_budget=600, reps=500)
    results = run_oracle(settings, tmp_path)
    means = _success(results)
    assert _line(means, "fixed", results) <= 0.3 and _line(means, "fixed_traj", results) <= 0.3
    assert results["trajectory"]["verdict"]["success"] == TRAJECTORY_PROOF
    steps = results["settings"]["env_steps"]
    for purpose in ("search", "search_fixed_traj", "search_schedule_traj"):
        assert settings.search_budget <= steps[purpose] < settings.search_budget + settings.search_episodes * 80


@pytest.mark.slow
def test_no_force_aware_skips_the_lines(tmp_path) -> None:
    grid = Grid(K={"axis": (300.0,)}, damping_ratio=(1.0,))
    settings = smoke_settings(UNIT_MASS_V1, grid=grid, episodes=3, select_episodes=2, search_budget=200,
                              force_aware=False)  # fmt: skip
    results = run_oracle(settings, tmp_path)
    assert "trajectory" not in results and len(results["configurations"]) == 3
    assert not (tmp_path / "search_fixed_traj.csv").exists()
