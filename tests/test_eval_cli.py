"""``impedance-gym eval`` end to end: a tiny PPO agent of our own and the scripted baseline on UnitMass-v0."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest
from helpers import run_cli

from impedance_gym.eval.configs.configuration import AgentConfiguration, ScriptedConfiguration, stiffness_levels
from impedance_gym.eval.records.run import evaluate
from impedance_gym.eval.stats.metrics import METRICS

UNIT_MASS = "impedance_gym/UnitMass-v0"
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def tiny_agent(tmp_path_factory):
    """A PPO run on UnitMass (variable_kd), 256 steps, with a best model: untrained, but a real agent folder."""
    from impedance_gym.train.config import resolve_config
    from impedance_gym.train.run import train

    out = tmp_path_factory.mktemp("agent") / "tiny_ppo"
    config = resolve_config(
        UNIT_MASS,
        "ppo",
        seed=3,
        steps=256,
        n_envs=1,
        hyperparams={"n_steps": 128, "batch_size": 64, "n_epochs": 1},
        run={"eval_freq": 128, "n_eval_episodes": 1, "checkpoint_freq": 0, "vec_env": "dummy"},
    )
    train(config, out, command="test_eval_cli", verbose=0)
    return out


@pytest.fixture(scope="module")
def eval_run(tiny_agent, tmp_path_factory):
    out = tmp_path_factory.mktemp("eval") / "unitmass"
    result = run_cli(
        "eval", "--env", UNIT_MASS, "--agents", str(tiny_agent), "--baseline", "--fixed-gains", "low", "high",
        "--episodes", "3", "--seeds", "0", "1", "--reps", "100", "--out", str(out),
    )  # fmt: skip
    return result, out


def test_levels_are_multiples_of_the_default_fixed_stiffness_within_bounds():
    import gymnasium as gym

    env = gym.make(UNIT_MASS)
    assert stiffness_levels(env, ["low", "medium", "high", "1234"]) == {
        "low": pytest.approx(100.0),
        "medium": 300.0,
        "high": 900.0,
        "1234": 1234.0,
    }
    with pytest.raises(ValueError, match="fixed gain level must be one of"):
        stiffness_levels(env, ["stiff"])


def test_every_configuration_meets_the_same_episodes():
    configs = [
        ScriptedConfiguration("a", UNIT_MASS),
        ScriptedConfiguration("b", UNIT_MASS, fixed_K=300.0, level="medium"),
    ]
    table, records = evaluate(configs, seeds=[0, 2], episodes=2)
    assert list(table["seed"]) == [0, 0, 2, 2] * 2 and list(table["episode"]) == [0, 1] * 4
    a, b = table[table["label"] == "a"], table[table["label"] == "b"]
    for name in METRICS:  # K = 300 is the default: identical rollouts
        np.testing.assert_array_equal(a[name].to_numpy(), b[name].to_numpy())
    assert (table["mean_stiffness"] == 300.0).all() and len(records["a"]) == 4


def test_two_processes_give_the_records_of_one():
    configs = [ScriptedConfiguration("a", UNIT_MASS), ScriptedConfiguration("b", UNIT_MASS, 900.0, "high")]
    finished = []
    table1, records1 = evaluate(configs, seeds=[0, 1], episodes=3, workers=1)
    table2, records2 = evaluate(
        configs, seeds=[0, 1], episodes=3, workers=2, on_done=lambda label, r: finished.append(label)
    )
    assert sorted(finished) == ["a", "b"]
    pd.testing.assert_frame_equal(table1, table2)
    for label in ("a", "b"):
        assert [(r.seed, r.episode) for r in records2[label]] == [(s, i) for s in (0, 1) for i in range(3)]
        for r1, r2 in zip(records1[label], records2[label], strict=True):
            np.testing.assert_array_equal(r1.force, r2.force)
    assert not table1[table1["label"] == "a"]["peak_force"].equals(table1[table1["label"] == "b"]["peak_force"])


@pytest.mark.slow
def test_eval_cli_exits_cleanly_and_prints_verdicts(eval_run):
    result, out = eval_run
    assert result.returncode == 0, result.stderr
    labels = [c["label"] for c in json.loads((out / "results.json").read_text())["configurations"]]
    for label in labels:  # one line per finished configuration, with its headline numbers; one table row each
        assert re.search(rf"^done {re.escape(label)}: success [\d.]+, mean peak force [\d.]+ N", result.stdout, re.M)
        assert re.search(rf"^{re.escape(label)} +6 +[\d.]+ \[", result.stdout, re.M)
    assert re.search(r"^configuration +n +success +peak force, N +return$", result.stdout, re.M)
    assert f"report: {out}/report.html" in result.stdout


@pytest.mark.slow
def test_eval_cli_writes_metrics_for_every_configuration_and_episode(eval_run, tiny_agent):
    _, out = eval_run
    table = pd.read_csv(out / "metrics.csv")
    label = f"{tiny_agent.name} (variable_kd)"
    expected = {
        label,
        f"{label} K=100 (low)",
        f"{label} K=900 (high)",
        "scripted K=100 (low)",
        "scripted K=900 (high)",
    }
    assert set(table["label"]) == expected
    assert (table.groupby("label").size() == 6).all()  # 3 episodes x 2 seeds
    assert set(METRICS) <= set(table.columns)
    fixed = table[table["label"] == f"{label} K=900 (high)"]
    np.testing.assert_allclose(fixed["mean_stiffness"], 900.0, rtol=1e-6)
    assert ((table["success"] == 0) | (table["success"] == 1)).all()

    results = json.loads((out / "results.json").read_text())
    assert results["settings"]["episodes_per_configuration"] == 6
    assert {c["label"]: c["gains"] for c in results["configurations"]}[label] == "learned"
    summary = pd.read_csv(out / "summary.csv")
    success = summary[summary["metric"] == "success"]
    assert (success["n"] == 6).all() and (success["mean_low"] <= success["mean"]).all()
    assert (success["mean"] <= success["mean_high"]).all()
    assert {row["reference"] for row in results["probability_of_improvement"]} == {label}


@pytest.mark.slow
def test_eval_cli_reports_say_who_wins_with_sample_sizes(eval_run):
    _, out = eval_run
    report = (out / "report.md").read_text()
    assert report.startswith(f"# Evaluation on {UNIT_MASS}")
    assert "n = 6 episodes per configuration" in report
    assert "95 % percentile-bootstrap CI" in report
    verdict_lines = [line for line in report.splitlines() if line.startswith("- **")]
    assert len(verdict_lines) >= 5
    assert all("wins significantly" in line or "not significant" in line or "no winner" in line
               for line in verdict_lines)  # fmt: skip
    assert "| n (episodes) |" in report and "Probability of improvement" in report
    assert "Over all ranked metrics: learned gains have the best mean on" in report
    page = (out / "report.html").read_text()
    assert page.startswith("<!DOCTYPE html>") and "<table" in page and 'src="bars.png"' in page
    # the verdict, then the headline figure, before any table; headers stick; no absolute path anywhere
    assert page.index('class="verdict"') < page.index('src="headline.png"') < page.index("<table")
    assert "thead th{position:sticky" in page and str(out) not in page and 'src="/' not in page
    for name in ("headline.png", "bars.png", "bars_detail.png", "profiles.png", "stiffness_vs_contact.png"):
        assert (out / name).read_bytes()[:8] == PNG


def test_eval_cli_without_anything_to_evaluate_fails(tmp_path):
    result = run_cli("eval", "--env", UNIT_MASS, "--out", str(tmp_path / "x"), timeout=60)
    assert result.returncode == 2
    assert "give --agents, --baseline and/or --oracle" in result.stderr


@pytest.mark.slow  # a CLI subprocess run (about 3 s): the slow tier's
def test_eval_cli_with_an_unreadable_oracle_run_fails_before_writing(tmp_path):
    result = run_cli("eval", "--env", UNIT_MASS, "--oracle", str(tmp_path / "none"), "--out", str(tmp_path / "x"))
    assert result.returncode == 2 and not (tmp_path / "x").exists()
    assert result.stderr.strip().endswith("results.json missing or unreadable)"), result.stderr


def test_grid_search_picks_the_best_mean_on_held_out_seeds():
    from impedance_gym.eval.records.build import build_configurations, grid_search

    template = ScriptedConfiguration("scripted", UNIT_MASS)
    best, grid = grid_search(template, [900.0, 100.0], seeds=[100], episodes=3, metric="peak_force")
    assert list(grid["K"]) == [900.0, 100.0] and (grid["n"] == 3).all()
    assert best == grid["K"].iloc[int(np.argmin(grid["mean"]))]  # lower peak force is better
    with pytest.raises(ValueError, match="grid metric must be one of"):
        grid_search(template, [100.0], seeds=[100], episodes=1, metric="mean_stiffness")
    with pytest.raises(ValueError, match="must be held out from the evaluation seeds"):
        build_configurations(UNIT_MASS, [], True, [], grid=[100.0], grid_seeds=[0], eval_seeds=[0, 1])
    configs, _, notes = build_configurations(
        UNIT_MASS, [], True, ["medium"], grid=[100.0, 900.0], grid_seeds=[100], grid_episodes=2, eval_seeds=[0]
    )
    best = notes["grid_search"]["scripted"]["best_K"]
    assert [c.level for c in configs] == ["medium", "best fixed"] and configs[1].fixed_K == best
    configs, _, notes = build_configurations(
        UNIT_MASS, [], True, ["medium", str(best)], grid=[100.0, 900.0], grid_seeds=[100], grid_episodes=2,
        eval_seeds=[0],
    )  # fmt: skip
    assert [c.level for c in configs] == ["medium", str(best)]  # the best value is a level already: no duplicate
    assert notes["grid_search"]["scripted"]["same_as"] == configs[1].label


def test_gains_category_of_each_configuration():
    assert AgentConfiguration("a", "dir", agent_gains="variable_kd").gains == "learned"
    assert AgentConfiguration("a", "dir", agent_gains="fixed").gains == "fixed (trained)"
    assert AgentConfiguration("a", "dir", fixed_K=300.0, agent_gains="variable_kd").gains == "fixed"
    assert ScriptedConfiguration("a", UNIT_MASS).gains == "fixed"
    families = [
        AgentConfiguration("a", "dir", agent_gains="variable_kd").family,
        AgentConfiguration("a", "dir", fixed_K=300.0, agent_gains="variable_kd").family,
        AgentConfiguration("a", "dir", agent_gains="fixed").family,
        ScriptedConfiguration("a", UNIT_MASS, 300.0).family,
    ]
    assert families == ["learned", "learned, gains held", "fixed-gain agent", "scripted"]
    assert ScriptedConfiguration("a", UNIT_MASS).to_dict()["kind"] == "baseline"


@pytest.mark.slow
def test_a_cartesian_level_scales_every_axis_and_an_agents_is_clipped_to_the_bounds():
    import gymnasium as gym

    from impedance_gym.eval.configs.configuration import build, stiffness_vector

    env = gym.make("impedance_gym/Reach-v0", gains="variable_kd")
    layout = env.unwrapped.layout
    default, high = np.asarray(layout.fixed.K), layout.bounds.K[1]
    factor = 1.5 * high[0] / default[0]  # past the upper bound on the first axis
    assert np.all(default * factor > high), "pick a factor that needs the clip"
    np.testing.assert_allclose(stiffness_vector(env, factor * default[0], clip=False), default * factor)
    np.testing.assert_allclose(stiffness_vector(env, factor * default[0], clip=True), high)
    # the rotational axes keep the default ratio to the translational ones (a scalar K* would break their bounds)
    half = stiffness_vector(env, 0.5 * default[0], clip=True)
    np.testing.assert_allclose(half[3:] / half[:3], default[3:] / default[:3])
    env.close()
    # the scripted baseline at a level: the fixed gains in force are the scaled default on every axis, unclipped
    policy, baseline_env = build(ScriptedConfiguration("b", "impedance_gym/Reach-v0", fixed_K=2 * default[0]))
    obs, _ = baseline_env.reset(seed=0)
    info = baseline_env.step(policy.predict(obs)[0])[4]
    np.testing.assert_allclose(info["K"], 2 * default)
    baseline_env.close()
