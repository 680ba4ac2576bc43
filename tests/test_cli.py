"""Smoke runs of the ``impedance-gym`` command line, each in a fresh interpreter."""

from __future__ import annotations

import functools
import json
import re
import subprocess
import sys

import pytest
from helpers import run_cli

run_cli = functools.partial(run_cli, timeout=120.0)


def test_help_lists_every_subcommand():
    result = run_cli("--help", timeout=30)
    assert result.returncode == 0, result.stderr
    for command in ("demo", "bench", "train", "eval"):
        assert command in result.stdout


def test_help_does_not_import_robosuite():
    code = "import sys, impedance_gym.cli as c; c.build_parser(); print('robosuite' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "False"


def test_bench_envs_prints_our_rows_and_raw_physics():
    result = run_cli("bench", "--envs", "--ids", "impedance_gym/Reach-v0", "--steps", "3", "--rounds", "1", timeout=120)
    assert result.returncode == 0, result.stderr
    rows = dict(re.findall(r"^\| (.+?) \| ([\d.]+) \| [\d.]+ \| .*\|$", result.stdout, flags=re.MULTILINE))
    assert set(rows) == {
        "impedance_gym/Reach-v0 (mujoco)",
        "impedance_gym/Reach-v0 (pinocchio)",
        "raw mj_step loop (same model, per policy step)",
    }
    assert all(float(rate) > 0 for rate in rows.values())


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


def test_bench_vector_prints_the_single_and_the_batched_unit_mass():
    result = run_cli("bench", "--vector", "--num-envs", "8", "--rounds", "1", timeout=60)
    assert result.returncode == 0, result.stderr
    single = re.search(r"^\| single env \(gym.make\) \| (\d+) \| 1.00x \|$", result.stdout, flags=re.MULTILINE)
    batched = re.search(r"^\| VectorEnv, N = 8 .*\| (\d+) \| ([\d.]+)x \|$", result.stdout, flags=re.MULTILINE)
    assert single and batched, result.stdout
    assert float(batched.group(2)) == pytest.approx(int(batched.group(1)) / int(single.group(1)), rel=0.02, abs=0.1)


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


def test_demo_evaluates_the_shipped_agents_and_writes_the_report(tmp_path):
    out = tmp_path / "demo"
    result = run_cli("demo", "--env", "impedance_gym/UnitMass-v0", "--episodes", "3", "--out", str(out), timeout=300)
    assert result.returncode == 0, result.stderr
    report = (out / "report.md").read_text()
    results = json.loads((out / "results.json").read_text())
    labels = [config["label"] for config in results["configurations"]]
    # both shipped UnitMass agents, the gain-learning one at three held stiffnesses, the baseline at three
    assert sum("unitmass_sac_variable_kd_seed0 (variable_kd)" in label for label in labels) == 4
    assert sum("unitmass_sac_fixed_seed0 (fixed)" in label for label in labels) == 1
    assert sum(label.startswith("scripted") for label in labels) == 3
    for label in labels:
        assert label in report
    assert "n = 3" in report or "| 3 |" in report
    assert (out / "report.html").is_file() and (out / "bars.png").is_file()


def test_demo_without_shipped_agents_for_the_env_fails_clearly(tmp_path):
    result = run_cli("demo", "--env", "impedance_gym/Reach-v0", "--out", str(tmp_path / "demo"), timeout=120)
    assert result.returncode == 2
    assert "no shipped agent was trained on 'impedance_gym/Reach-v0'" in result.stderr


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
