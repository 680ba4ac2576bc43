"""Smoke runs of the ``impedance-gym`` command line, each in a fresh interpreter."""

from __future__ import annotations

import functools
import json
import os
import re
import subprocess
import sys

import pytest
from helpers import run_cli

run_cli = functools.partial(run_cli, timeout=120.0)


def test_help_lists_every_subcommand():
    from impedance_gym.cli import build_parser

    help_text = build_parser().format_help()
    # the subcommand rows ("    eval    compare learned gains ..."), not words such as "evaluate" in the prose
    listed = re.findall(r"^ {4}([\w-]+)(?: {2,}\S|\n {10,}\S)", help_text, flags=re.MULTILINE)
    assert listed == ["demo", "compile", "bench", "train", "eval", "oracle", "campaign-report", "campaign", "paired",
                      "physics-check", "noise-probe", "curves", "gain-limits"]  # fmt: skip


def test_demo_defaults_match_the_module():
    from impedance_gym.cli import DEMO_ENV, DEMO_EPISODES
    from impedance_gym.eval.campaign.demo import DEMO_ENV as MODULE_ENV
    from impedance_gym.eval.campaign.demo import DEMO_EPISODES as MODULE_DEFAULT

    assert (DEMO_EPISODES, DEMO_ENV) == (MODULE_DEFAULT, MODULE_ENV)


def test_demo_pairs_the_learned_agent_with_a_fixed_agent_of_its_budget():
    from impedance_gym.eval.campaign.demo import pick_agents, training_budget, training_score

    picked = pick_agents("impedance_gym/UnitMass-v1")
    # the best-scored learned agent is an sbx 200k one (issue 24); its partner is the best sbx 200k fixed agent,
    # not the PPO fixed agents of other budgets
    assert picked == {"learned": "unitmass_v1_sbx_sac_variable_kd_seed0_200k",
                      "fixed": "unitmass_v1_sbx_sac_fixed_seed2_200k"}  # fmt: skip
    assert training_budget(picked["learned"]) == training_budget(picked["fixed"]) == ("sbx_sac", 200_000)
    assert training_score("unitmass_v1_sbx_sac_fixed_seed0_200k") < training_score(picked["fixed"])
    assert training_budget("unitmass_v1_ppo_fixed_seed2") == ("ppo", 1_000_000)


BAD_INPUT = [
    (["demo", "--episodes", "0"], "impedance-gym demo: --episodes must be at least 1, got 0"),
    (["demo", "--workers", "0"], "impedance-gym demo: --workers must be at least 1, got 0"),
    (["demo", "--env", "impedance_gym/Nope-v0"], "impedance-gym demo: unknown env 'impedance_gym/Nope-v0'"),
    (["demo", "--env", "impedance_gym/Reach-v0"], "impedance-gym demo: no shipped agent was trained on "
     "'impedance_gym/Reach-v0'"),
    (["demo", "--level", "stiff"], "impedance-gym demo: fixed gain level must be one of"),
    (["eval", "--env", "impedance_gym/UnitMass-v0", "--baseline", "--episodes", "0"],
     "impedance-gym eval: --episodes must be at least 1, got 0"),
    (["eval", "--env", "impedance_gym/UnitMass-v0", "--agents", "no_such_agent"],
     "impedance-gym eval: no shipped agent named 'no_such_agent'"),
    (["eval", "--env", "impedance_gym/UnitMass-v0", "--agents", "door_sac_fixed_seed0"],
     "impedance-gym eval: agent 'door_sac_fixed_seed0' was trained on 'impedance_gym/Door-v0', not "
     "'impedance_gym/UnitMass-v0'"),
    (["eval", "--env", "Nope-v9", "--baseline"], "impedance-gym eval: unknown env 'Nope-v9'"),
]  # fmt: skip


@pytest.mark.parametrize(("argv", "message"), BAD_INPUT)
def test_bad_input_gives_one_line_and_exit_2_before_any_rollout(argv, message, tmp_path, capsys, monkeypatch):
    from impedance_gym import cli
    from impedance_gym.eval.records import run

    def no_rollouts(*args, **kwargs):
        raise AssertionError("a rollout started")

    monkeypatch.setattr(run, "run_records", no_rollouts)
    assert cli.main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1, err
    assert not (tmp_path / "out").exists()  # nothing created either


def test_output_is_never_overwritten_silently(tmp_path, capsys, monkeypatch):
    from impedance_gym import cli
    from impedance_gym.eval.records import run
    from impedance_gym.eval.report.output import check_output

    monkeypatch.setattr(run, "run_records", lambda *a, **k: (_ for _ in ()).throw(AssertionError("a rollout ran")))
    out = tmp_path / "run"
    out.mkdir()
    (out / "results.json").write_text("{}")
    argv = ["eval", "--env", "impedance_gym/UnitMass-v0", "--baseline", "--out", str(out)]
    assert cli.main(argv) == 2
    assert capsys.readouterr().err == (
        f"impedance-gym eval: output directory {str(out)!r} already holds a run (results.json); pass --overwrite "
        "or choose another --out\n"
    )
    assert (out / "results.json").read_text() == "{}"
    assert check_output(out, overwrite=True) == out  # --overwrite lets it through
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert cli.main(["demo", "--out", str(blocker / "sub")]) == 2
    assert "is not writable: Not a directory" in capsys.readouterr().err
    assert cli.main(["demo", "--out", str(blocker)]) == 2
    assert f"output {str(blocker)!r} exists and is not a directory" in capsys.readouterr().err


@pytest.mark.slow
def test_import_silences_only_robosuites_start_up_warnings():
    code = (  # robosuite imported by the env (as a user's script does), not before it
        "import gymnasium as gym, impedance_gym, logging; gym.make('impedance_gym/PegInHole-v0').close(); "
        "logging.getLogger('robosuite_logs').warning('kept: ours')"
    )
    quiet = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert quiet.returncode == 0, quiet.stderr
    assert "private macro file" not in quiet.stderr and "mink" not in quiet.stderr
    assert "Loading controller configuration" not in quiet.stderr  # building an env prints nothing either
    assert "kept: ours" in quiet.stderr  # the filter drops the start-up messages, not robosuite's logger
    env = {**os.environ, "IMPEDANCE_GYM_ROBOSUITE_WARNINGS": "1"}
    loud = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False,
                          env=env)  # fmt: skip
    assert "No private macro file found" in loud.stderr


def test_help_does_not_import_robosuite():
    code = "import sys, impedance_gym.cli as c; c.build_parser(); print('robosuite' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "False"


@pytest.mark.slow
def test_bench_envs_prints_our_rows_and_raw_physics():
    result = run_cli("bench", "--envs", "--ids", "impedance_gym/Reach-v0", "--steps", "3", "--rounds", "1", timeout=120)
    assert result.returncode == 0, result.stderr
    pattern = r"^\| (.+?) \| ([\d.]+) \| [\d.]+ \(\d+-\d+\) \| .* \| (\d*%?) \|$"
    rows = {name: (rate, share) for name, rate, share in re.findall(pattern, result.stdout, flags=re.MULTILINE)}
    assert set(rows) == {
        "impedance_gym/Reach-v0 (mujoco)",
        "impedance_gym/Reach-v0 (pinocchio)",
        "raw mj_step loop (Reach-v0 scene, per policy step)",
    }
    assert all(float(rate) > 0 for rate, _ in rows.values())
    # every arm env gets its share of the raw loop of its own scene
    assert rows["impedance_gym/Reach-v0 (mujoco)"][1].endswith("%")
    assert rows["impedance_gym/Reach-v0 (pinocchio)"][1].endswith("%")


@pytest.mark.slow
def test_bench_profile_parts_add_up_to_the_policy_step():
    result = run_cli("bench", "--profile", "--ids", "impedance_gym/Door-v0", "--steps", "20", timeout=120)
    assert result.returncode == 0, result.stderr
    parts = [float(x) for x in re.findall(r"^\| (?!\*\*).+? \| ([\d.]+) \(\d+%\) \|$", result.stdout, flags=re.M)]
    total = float(re.search(r"^\| \*\*policy step\*\* \| \*\*([\d.]+)\*\* \|$", result.stdout, flags=re.M)[1])
    assert len(parts) == 11 and total > 0
    assert sum(parts) == pytest.approx(total, abs=6)  # each rounded to 1 µs
    assert all(part >= 0 for part in parts)


@pytest.mark.slow
def test_bench_train_prints_env_rate_training_rate_ratio_and_learner_share():
    # UnitMass (cheap) through the same code as the contact tasks: its default config, a probe env, two gains modes.
    result = run_cli(
        "bench", "--train", "--ids", "impedance_gym/UnitMass-v0", "--train-steps", "2048", timeout=180
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    rows = re.findall(
        r"^\| impedance_gym/UnitMass-v0 \| (\w+) \| (\w+) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \| "
        r"([\d.]+)x \| (\d+)% \| ([\d.]+) \|$",
        result.stdout,
        flags=re.MULTILINE,
    )
    assert [(gains, algo) for gains, algo, *_ in rows] == [("variable_kd", "ppo"), ("fixed", "ppo")], result.stdout
    for _, _, env_rate, env_cpu_rate, train_rate, ratio, share, train_cpu_rate in rows:
        assert float(env_rate) > 0 and float(env_cpu_rate) > 0 and float(train_rate) > 0 and float(train_cpu_rate) > 0
        assert float(ratio) == pytest.approx(float(train_rate) / float(env_rate), rel=0.02, abs=0.01)
        assert 0 < int(share) < 100


@pytest.mark.slow
def test_bench_vector_prints_the_single_and_the_batched_unit_mass():
    result = run_cli("bench", "--vector", "--num-envs", "8", "--rounds", "1", timeout=60)
    assert result.returncode == 0, result.stderr
    single = re.search(r"^\| single env \(gym.make\) \| (\d+) \| 1.00x \|$", result.stdout, flags=re.MULTILINE)
    batched = re.search(r"^\| VectorEnv, N = 8 .*\| (\d+) \| ([\d.]+)x \|$", result.stdout, flags=re.MULTILINE)
    assert single and batched, result.stdout
    assert float(batched.group(2)) == pytest.approx(int(batched.group(1)) / int(single.group(1)), rel=0.02, abs=0.1)


@pytest.mark.slow
def test_bench_controller_prints_every_row():
    result = run_cli("bench", "--controller", "--repeats", "10", "--batches", "3", timeout=60)
    assert result.returncode == 0, result.stderr
    rows = re.findall(
        r"^\| (joint|cartesian) +\| (mujoco|pinocchio) +\| +([\d.]+) \| +([\d.]+) \| +([\d.]+) \|$",
        result.stdout,
        flags=re.MULTILINE,
    )
    assert {(space, model) for space, model, *_ in rows} == {
        (space, model) for space in ("joint", "cartesian") for model in ("mujoco", "pinocchio")
    }
    for _, _, law_us, step_us, ratio in rows:
        law_us, step_us, ratio = float(law_us), float(step_us), float(ratio)
        assert 0 < law_us < 1e5 and 0 < step_us < 1e5
        assert ratio == pytest.approx(law_us / step_us, rel=0.02, abs=0.01)


@pytest.mark.slow
def test_demo_evaluates_the_shipped_agents_and_writes_the_report(tmp_path):
    out = tmp_path / "demo"
    argv = ("demo", "--env", "impedance_gym/UnitMass-v0", "--episodes", "3", "--seeds", "0", "1", "--out", str(out))
    result = run_cli(*argv, timeout=300)
    assert result.returncode == 0, result.stderr
    report = (out / "report.md").read_text()
    results = json.loads((out / "results.json").read_text())
    labels = [config["label"] for config in results["configurations"]]
    # one per family: the campaign's learned and fixed-gain agents with the best training score, the baseline
    assert labels == ["unitmass_ppo_variable_kd_seed1 (variable_kd)", "unitmass_ppo_fixed_seed1 (fixed)",
                      "scripted K=300 (medium)"]  # fmt: skip
    assert [c["family"] for c in results["configurations"]] == ["learned", "fixed-gain agent", "scripted"]
    for label in labels:
        assert label in report
        assert f"done {label}: success" in result.stdout
    assert "n = 6 episodes per configuration" in report
    assert re.search(r"^demo: [\d.]+ s wall: rollouts [\d.]+ s, statistics [\d.]+ s", result.stdout, re.M)
    assert "No private macro file" not in result.stderr
    stages = results["settings"]["stage_seconds"]
    assert set(stages) == {"configurations", "rollouts", "statistics", "plots", "report"}
    assert all(v >= 0 for v in stages.values()) and results["settings"]["workers"] == 2
    assert (out / "report.html").is_file() and (out / "headline.png").read_bytes()[:4] == b"\x89PNG"
    again = run_cli(*argv, timeout=120)  # the same --out again: refused, nothing rewritten
    assert again.returncode == 2 and "already holds a run" in again.stderr
    assert json.loads((out / "results.json").read_text()) == results


@pytest.mark.slow
def test_step_response_demo_writes_plot_and_sane_summary(tmp_path):
    out = tmp_path / "demo"
    result = run_cli("demo", "--step-response", "--out", str(out), timeout=120)
    assert result.returncode == 0, result.stderr
    assert "| M* = 2 kg, F/T feedback |" in result.stdout
    png = out / "step_response.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert "| run |" in (out / "summary.md").read_text()

    summary = json.loads((out / "summary.json").read_text())
    runs = {(r["inertia_kg"], r["ext_force_source"]): r for r in summary["runs"]}
    assert set(runs) == {(2.0, "ft_sensor"), (30.0, "ft_sensor"), (2.0, "none")}
    for inertia in (2.0, 30.0):
        ratios = runs[inertia, "ft_sensor"]["ratio_fitted_over_designed"]
        assert ratios["natural_frequency"] == pytest.approx(1.0, abs=0.05)
        assert ratios["damping_ratio"] == pytest.approx(1.0, abs=0.1)
        assert ratios["static_deflection"] == pytest.approx(1.0, abs=0.05)
        assert ratios["inertia"] == pytest.approx(1.0, abs=0.1)
    # Without force feedback the arm keeps its own inertia (about 9 kg along x here), not M* = 2 kg.
    blind = runs[2.0, "none"]
    assert blind["fitted"]["inertia"] == pytest.approx(blind["arm_inertia_x_kg"], rel=0.2)
    assert blind["ratio_fitted_over_designed"]["static_deflection"] < 0.5
