"""The campaign's learning curves (issue 13): read back per gains mode and seed, drawn with the oracle's lines."""

from __future__ import annotations

import json

import numpy as np
import pytest

from impedance_gym.cli import main
from impedance_gym.eval.campaign.curves import CampaignError, oracle_levels, plot_campaign, training_curves

PNG = b"\x89PNG\r\n\x1a\n"


def _campaign(tmp_path):
    runs = tmp_path / "runs"
    rng = np.random.default_rng(0)
    for gains, level in (("variable_kd", 0.9), ("fixed", 0.5)):
        for seed in (0, 1):
            folder = runs / f"{gains}_seed{seed}" / "eval"
            folder.mkdir(parents=True)
            successes = rng.random((4, 10)) < level
            np.savez(folder / "evaluations.npz", timesteps=np.arange(1, 5) * 1000, results=rng.normal(size=(4, 10)),
                     ep_lengths=np.full((4, 10), 60), successes=successes)  # fmt: skip
    (runs / "notes").mkdir()  # not a run: ignored
    oracle = tmp_path / "oracle"
    oracle.mkdir()
    fixed = {"label": "best fixed (K=1)", "kind": "fixed", "fixed": {"K": [1.0], "damping_ratio": [1.0], "M": [0.1]}}
    schedule = {
        "free": {"K": {"axis": 300.0}, "damping_ratio": {}, "M": {}},
        "contact": {"K": {"axis": 100.0}, "damping_ratio": {}, "M": {}},
        "contact_threshold": 1.0,
        "force_gain": 0.5,
        "force_ref": 10.0,
        "force_deadband": [8.0, 12.0],
    }
    results = {
        "settings": {"env_id": "impedance_gym/UnitMass-v0", "gains": "variable_kd", "env_kwargs": {}},
        "best_schedule": "hand schedule",
        "configurations": [fixed, {"label": "hand schedule", "kind": "hand", "schedule": schedule}],
        "summary": [
            {"label": "best fixed (K=1)", "metric": "success", "mean": 0.46},
            {"label": "hand schedule", "metric": "success", "mean": 1.0},
        ],
    }
    (oracle / "results.json").write_text(json.dumps(results))
    return runs, oracle


def test_curves_are_the_mean_over_each_evaluations_episodes(tmp_path):
    runs, _ = _campaign(tmp_path)
    curves = training_curves(runs, "success")
    assert set(curves) == {"variable_kd", "fixed"} and set(curves["fixed"]) == {0, 1}
    steps, values = curves["variable_kd"][1]
    expected = np.load(runs / "variable_kd_seed1" / "eval" / "evaluations.npz")["successes"].mean(axis=1)
    np.testing.assert_array_equal(steps, [1000, 2000, 3000, 4000])
    np.testing.assert_array_equal(values, expected)


def test_plot_draws_the_oracle_lines_at_its_evaluation_means(tmp_path):
    runs, oracle = _campaign(tmp_path)
    assert oracle_levels(oracle) == {"best fixed": 0.46, "best schedule": 1.0}
    drawn = plot_campaign(runs, oracle, tmp_path / "curves.png")
    assert (tmp_path / "curves.png").read_bytes()[:8] == PNG
    assert drawn["oracle"] == {"best fixed": 0.46, "best schedule": 1.0} and len(drawn["curves"]["fixed"]) == 2


def test_bad_input_gives_typed_errors(tmp_path, capsys):
    with pytest.raises(CampaignError, match=r"^curve metric must be one of \['success', 'return'\], got 'energy'$"):
        training_curves(tmp_path, "energy")
    with pytest.raises(CampaignError, match=r"^no training evaluations under '.*empty' \(<gains>_seed<S>"):
        training_curves(tmp_path / "empty")
    assert main(["campaign", "--runs", str(tmp_path / "empty"), "--png", str(tmp_path / "x.png")]) == 2
    assert capsys.readouterr().err.startswith("impedance-gym campaign: no training evaluations under")
