"""Robustness sweeps (``eval --sweep``) and episode videos (``eval --video``): definitions, merging, verdicts on
hand-made tables with known answers, and a small end-to-end run on Reach-v0."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest
from helpers import run_cli

from impedance_gym.envs.feedback import SensorRealism
from impedance_gym.eval import robustness as rb
from impedance_gym.eval.configs.configuration import AgentConfiguration, ScriptedConfiguration

REACH = "impedance_gym/Reach-v0"
PEG = "impedance_gym/PegInHole-v0"
UNIT_MASS = "impedance_gym/UnitMass-v0"
PNG = b"\x89PNG\r\n\x1a\n"


# -- definitions ---------------------------------------------------------------------------------------------------
def test_model_error_points_are_pinocchio_mass_factors_and_unmodelled_friction():
    sweep = rb.parse_sweep("model_error", REACH)
    assert [p.token for p in sweep.points] == ["0.8", "1.0", "1.2", "nofriction"]
    assert [dict(p.overrides) for p in sweep.points] == [
        {"model": "pinocchio", "mass_scale": 0.8, "model_friction": True},
        {"model": "pinocchio", "mass_scale": 1.0, "model_friction": True},
        {"model": "pinocchio", "mass_scale": 1.2, "model_friction": True},
        {"model": "pinocchio", "mass_scale": 1.0, "model_friction": False},
    ]
    assert [p.nominal for p in sweep.points] == [False, True, False, False]
    assert not sweep.numeric  # the friction point has no place on the mass axis


def test_sensor_and_hole_points_have_the_documented_sizes_and_units():
    noise = rb.parse_sweep("ft_noise", REACH)
    assert [p.size for p in noise.points] == [0.0, 0.5, 1.0, 2.0, 5.0] and noise.points[0].nominal
    assert dict(noise.points[3].overrides) == {"sensor": {"noise_std": (2.0, 2.0, 2.0, 0.2, 0.2, 0.2)}}
    delay = rb.parse_sweep("ft_delay=0,10", REACH)
    assert [p.label for p in delay.points] == ["0 steps (0 ms)", "10 steps (20 ms)"]
    assert dict(delay.points[1].overrides) == {"sensor": {"delay_steps": 10}}
    hole = rb.parse_sweep("hole_error", PEG)
    assert [p.size for p in hole.points] == [0.0, 2.0, 5.0, 10.0]
    assert [dict(p.overrides)["hole_position_noise"] for p in hole.points] == pytest.approx([0, 0.002, 0.005, 0.01])
    assert [p.nominal for p in hole.points] == [False, True, False, False]  # 2 mm is the env's default


@pytest.mark.parametrize(
    ("spec", "env_id", "message"),
    [
        ("wobble", REACH, "unknown sweep 'wobble'; sweeps: ['ft_delay', 'ft_noise', 'hole_error', 'model_error']"),
        ("hole_error", REACH, "sweep 'hole_error' applies only to ['PegInHole-v0'], not 'impedance_gym/Reach-v0'"),
        ("model_error", UNIT_MASS, "sweep 'model_error' applies only to"),
        ("ft_delay=2.5", REACH, "delay must be a non-negative whole number of physics steps, got '2.5'"),
        ("ft_noise=-1", REACH, "noise std must be non-negative"),
        ("ft_noise=0,x", REACH, "size 'x' is not a number"),
        ("ft_noise=0,0", REACH, "repeated size"),
        ("ft_noise=", REACH, "empty size"),
        ("hole_error=30", PEG, "must be in [0, 20] mm"),
        ("model_error=0", REACH, "mass factor must be positive"),
    ],
)
def test_bad_sweeps_raise_value_errors(spec, env_id, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        rb.parse_sweep(spec, env_id)


def test_a_sweep_may_be_given_once():
    with pytest.raises(ValueError, match="each sweep may be given once"):
        rb.parse_sweeps(["ft_noise", "ft_noise=1"], REACH)


# -- merging -------------------------------------------------------------------------------------------------------
def test_sensor_overrides_update_the_configurations_own_sensor():
    base = {"sensor": SensorRealism(bias=1.0, cutoff_hz=50.0), "gains": "fixed"}
    merged = rb.merge_env_kwargs(base, {"sensor": {"noise_std": 2.0}, "mass_scale": 1.2})
    assert merged == {"sensor": SensorRealism(noise_std=2.0, bias=1.0, cutoff_hz=50.0), "gains": "fixed",
                      "mass_scale": 1.2}  # fmt: skip
    assert base["sensor"] == SensorRealism(bias=1.0, cutoff_hz=50.0)  # not modified
    assert rb.merge_env_kwargs({}, {"sensor": {"delay_steps": 5}}) == {"sensor": SensorRealism(delay_steps=5)}
    assert rb.merge_env_kwargs({"sensor": {"bias": 0.5}}, {"sensor": {"delay_steps": 1}}) == {
        "sensor": SensorRealism(bias=0.5, delay_steps=1)
    }
    with pytest.raises(TypeError, match=r"sensor override fields must be among .* got \['gain'\]"):
        rb.merge_env_kwargs({}, {"sensor": {"gain": 1.0}})


def test_point_configurations_merge_overrides_and_keep_labels():
    configs = [
        ScriptedConfiguration("scripted", REACH, 300.0, "low", (("control_freq", 10.0), ("mass_scale", 0.5))),
        AgentConfiguration("agent", "some/run"),
    ]
    point = rb.parse_sweep("model_error=1.2", REACH).points[0]
    swept = rb.point_configurations(configs, point)
    assert [c.label for c in swept] == ["scripted", "agent"] and swept[0].fixed_K == 300.0
    assert dict(swept[0].env_kwargs) == {"control_freq": 10.0, "mass_scale": 1.2, "model": "pinocchio",
                                         "model_friction": True}  # fmt: skip
    assert dict(swept[1].env_kwargs) == {"model": "pinocchio", "mass_scale": 1.2, "model_friction": True}
    assert dict(configs[0].env_kwargs)["mass_scale"] == 0.5


# -- statistics and verdicts ---------------------------------------------------------------------------------------
def _table(sweep: rb.Sweep, values: dict[tuple[str, str], tuple[list[float], list[float]]]) -> pd.DataFrame:
    """Rows like run_sweeps': (label, token) -> (success per episode, peak force per episode); return = -force."""
    points = {p.token: p for p in sweep.points}
    rows = []
    for (label, token), (success, force) in values.items():
        for episode, (s, f) in enumerate(zip(success, force, strict=True)):
            point = points[token]
            rows.append(dict(sweep=sweep.name, point=token, point_label=point.label, size=point.size,
                             nominal=point.nominal, label=label, gains="fixed", episode=episode, success=s,
                             peak_force=f, **{"return": -f}))  # fmt: skip
    return pd.DataFrame(rows)


def test_summary_and_verdict_have_known_answers():
    sweep = rb.parse_sweep("ft_delay=0,10", REACH)
    table = _table(
        sweep,
        {
            ("stiff", "0"): ([1, 1, 1, 1], [10, 10, 10, 10]),
            ("stiff", "10"): ([0, 0, 0, 0], [90, 95, 100, 105]),
            ("soft", "0"): ([1, 1, 1, 1], [10, 11, 9, 10]),
            ("soft", "10"): ([1, 1, 0, 1], [20, 21, 19, 20]),
        },
    )
    summary = rb.summarize_sweeps(table, reps=200)
    assert len(summary) == 2 * 2 * len(rb.SWEEP_METRICS)
    row = summary[(summary["label"] == "stiff") & (summary["point"] == "10") & (summary["metric"] == "peak_force")]
    assert row["mean"].item() == 97.5 and row["n"].item() == 4 and 90 <= row["mean_low"].item() < 97.5
    best, worst = rb.holds_up_best(summary[summary["sweep"] == "ft_delay"])
    assert best == "soft" and worst == {"stiff": (0.0, 97.5, -97.5), "soft": (0.75, 20.0, -20.0)}

    verdict = rb.sweep_verdict(summary, sweep, {"stiff": "fixed", "soft": "fixed"})
    assert verdict.best == "soft" and verdict.worst_success == {"stiff": 0.0, "soft": 0.75}
    by_point = {(label, v.metric): v for label, v in verdict.point_verdicts}
    assert by_point[("10 steps (20 ms)", "peak_force")].significant  # 20 N against 97.5 N, CIs far apart
    assert by_point[("0 steps (0 ms)", "success")].best == ""  # all succeed: no winner
    at_zero = by_point[
        ("0 steps (0 ms)", "peak_force")
    ]  # 10 N against 10 N: the first given is best, not significantly
    assert at_zero.best == "stiff" and at_zero.ties == ("soft",) and not at_zero.significant
    assert verdict.not_significant["peak_force"] == ("0 steps (0 ms)",)
    assert "**soft** (fixed gains) holds up best" in verdict.sentence
    assert "peak_force: the best wins significantly at 10 steps (20 ms); differences are **not significant** at " \
           "0 steps (0 ms)." in verdict.sentence  # fmt: skip
    assert "success: " in verdict.sentence and "all are equal at 0 steps (0 ms)" in verdict.sentence


def test_equal_configurations_hold_up_equally_and_one_has_nothing_to_compare():
    sweep = rb.parse_sweep("ft_noise=0,2", REACH)
    same = {(label, token): ([1, 0], [5, 5]) for label in ("a", "b") for token in ("0", "2")}
    summary = rb.summarize_sweeps(_table(sweep, same), reps=100)
    assert "a, b hold up equally" in rb.sweep_verdict(summary, sweep, {}).sentence
    alone = rb.summarize_sweeps(_table(sweep, {("a", "0"): ([1], [5]), ("a", "2"): ([1], [5])}), reps=100)
    verdict = rb.sweep_verdict(alone, sweep, {})
    assert verdict.best == "" and "only one configuration (a)" in verdict.sentence


def test_run_sweeps_rejects_no_episodes():
    with pytest.raises(ValueError, match="sweep episodes must be at least 1, got 0"):
        rb.run_sweeps([ScriptedConfiguration("a", REACH)], [], [0], 0)


# -- end to end ----------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sweep_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "reach"
    result = run_cli(
        "eval", "--env", REACH, "--baseline", "--fixed-gains", "low", "medium", "--episodes", "1", "--seeds", "0",
        "--sweep", "ft_noise=0,5", "--sweep-episodes", "1", "--reps", "50", "--out", str(out),
    )  # fmt: skip
    return result, out


@pytest.mark.slow
def test_eval_sweep_writes_rows_plot_and_report_section(sweep_run):
    result, out = sweep_run
    assert result.returncode == 0, result.stderr
    table = pd.read_csv(out / "robustness.csv")
    labels = ["scripted K=166.667 (low)", "scripted K=500 (medium)"]
    assert list(zip(table["sweep"], table["size"], table["label"], table["episode"], strict=True)) == [
        ("ft_noise", 0.0, labels[0], 0), ("ft_noise", 0.0, labels[1], 0),
        ("ft_noise", 5.0, labels[0], 0), ("ft_noise", 5.0, labels[1], 0),
    ]  # fmt: skip
    assert list(table["nominal"]) == [True, True, False, False]
    # The nominal size is the main comparison's condition over the same episodes: identical rollouts.
    main = pd.read_csv(out / "metrics.csv").set_index("label")
    nominal = table[table["size"] == 0.0].set_index("label")
    for column in ("success", "return", "peak_force", "energy"):
        np.testing.assert_array_equal(nominal.loc[labels, column].to_numpy(), main.loc[labels, column].to_numpy())
    noisy = table[table["size"] == 5.0].set_index("label")
    assert (noisy.loc[labels, "energy"].to_numpy() != nominal.loc[labels, "energy"].to_numpy()).all()

    assert (out / "robustness_ft_noise.png").read_bytes()[:8] == PNG
    summary = json.loads((out / "robustness.json").read_text())
    assert summary["episodes_per_point"] == 1 and [s["name"] for s in summary["sweeps"]] == ["ft_noise"]
    assert {(r["point"], r["label"], r["metric"]) for r in summary["summary"]} == {
        (point, label, metric) for point in ("0", "5") for label in labels for metric in rb.SWEEP_METRICS
    }
    report = (out / "report.md").read_text()
    section = report[report.index("## Robustness") :]
    assert "**ft_noise**" in section and "holds up" in section and "robustness_ft_noise.png" in section
    assert "| 0 N (nominal) | 5 N |" in section
    assert "<h2>Robustness</h2>" in (out / "report.html").read_text()
    assert "- robustness: ft_noise" in result.stdout


def test_eval_rejects_a_bad_sweep_before_running(capsys):
    from impedance_gym.cli import main

    assert main(["eval", "--env", REACH, "--baseline", "--sweep", "hole_error"]) == 2
    assert "sweep 'hole_error' applies only to ['PegInHole-v0']" in capsys.readouterr().err
    assert main(["eval", "--env", REACH, "--baseline", "--sweep", "wobble"]) == 2
    assert "unknown sweep 'wobble'" in capsys.readouterr().err


# -- videos --------------------------------------------------------------------------------------------------------
def test_episode_order_and_video_names():
    from impedance_gym.eval.records.video import episode_order, video_name

    assert episode_order([0, 1], 2, 3) == [(0, 0), (0, 1), (1, 0)]
    assert episode_order([4], 2, 5) == [(4, 0), (4, 1)]
    assert video_name("scripted K=500 (medium)", 0, 1) == "scripted_K=500_medium_seed0_ep1.mp4"


@pytest.mark.slow
def test_videos_hold_one_frame_per_step_plus_the_reset(tmp_path):
    imageio = pytest.importorskip("imageio.v3")
    pytest.importorskip("imageio_ffmpeg")
    from impedance_gym.eval.records.video import record_videos

    config = ScriptedConfiguration("scripted short", REACH, env_kwargs=(("max_episode_steps", 4),))
    files = record_videos([config], [0, 1], episodes=1, count=1, out_dir=tmp_path / "videos")
    assert [f.name for f in files] == ["scripted_short_seed0_ep0.mp4"]
    frames = imageio.imread(files[0])
    assert frames.shape == (5, 240, 320, 3) and frames.std() > 1.0  # not a blank render


def test_videos_need_an_env_that_renders_rgb_arrays():
    from impedance_gym.eval.records.video import VideoUnavailableError, check_renderable

    check_renderable(REACH)
    with pytest.raises(VideoUnavailableError, match=r"impedance_gym/UnitMass-v0 cannot render video frames"):
        check_renderable(UNIT_MASS)
