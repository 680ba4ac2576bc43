"""The oracle (issue #12): gap verdicts, schedules on the scripted trajectory, bad input. UnitMass only (fast)."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from helpers import run_cli

import impedance_gym  # noqa: F401  (registers the envs)
from impedance_gym.eval.oracle import (
    GAP_THRESHOLD,
    Candidate,
    Grid,
    GridError,
    GridOverride,
    OracleError,
    OracleSettings,
    OutputDirError,
    SearchSpace,
    UnknownTaskError,
    check_out_dir,
    compare_candidates,
    default_grid,
    fixed_candidate,
    gap_verdict,
    oracle_task,
    parse_group_values,
    run_oracle,
    smoke_settings,
)
from impedance_gym.policies.schedules import (
    PhaseGains,
    ScheduledPolicy,
    ScheduleError,
    ScheduleParams,
    axis_groups,
    hand_schedule,
)

UNIT_MASS = "impedance_gym/UnitMass-v0"


@pytest.fixture
def env():
    env = gym.make(UNIT_MASS, gains="variable_kd")
    yield env
    env.close()


def _verdict(found, label, metric):
    return next(v for v in found if v.schedule == label and v.metric == metric)


@pytest.mark.slow  # over a second of CPU: the slow tier (make test-all)
def test_known_schedule_beats_a_stiff_fixed_gain_and_the_oracle_says_gap(env):
    # The scripted goal lies F_mid / K* past the surface estimate, K* the stiffness in force. Held at K* = 3000 N/m
    # that is 3.3 mm, so the force is in the 8-12 N band only if the estimate is within 0.67 mm of the surface
    # (sigma = 1 cm): every episode fails. The hand schedule starts at 300 N/m and corrects K* at contact from
    # the force reading, so it succeeds in many episodes where the estimate is off.
    stiff = fixed_candidate(env, {"K": {"axis": 3000.0}, "damping_ratio": {"all": 1.0}}, label="K=3000")
    hand = Candidate("hand", "hand", schedule=hand_schedule(env))
    table, records, found = compare_candidates(
        env, [stiff, hand], "K=3000", ["success", "peak_force"], episodes=20, reps=500
    )
    success = _verdict(found, "hand", "success")
    assert success.gap
    assert success.diff_low > 0 and success.relative >= GAP_THRESHOLD
    # The verdict's numbers are the table's: paired mean difference over the same 20 episodes.
    by_label = {label: group["success"].to_numpy() for label, group in table.groupby("label")}
    assert success.diff == pytest.approx(np.mean(by_label["hand"] - by_label["K=3000"]), abs=1e-12)
    assert success.n == 20
    # The schedule really moved K* (it is not a fixed gain in disguise).
    assert np.ptp(np.concatenate([r.stiffness[:, 0] for r in records["hand"]])) > 50.0


def test_a_constant_schedule_equal_to_the_fixed_gain_shows_no_gap(env):
    # The schedule path (ScheduledPolicy) and the fixed path (FixedGainsPolicy) give the same episodes when
    # the schedule is constant and equal to the fixed gain: every paired difference is exactly 0: no gap.
    fixed = fixed_candidate(env, {"K": {"axis": 300.0}, "damping_ratio": {"all": 1.0}}, label="K=300")
    same = PhaseGains(K={"axis": 300.0}, damping_ratio={"axis": 1.0})
    constant = Candidate("constant schedule", "hand", schedule=ScheduleParams(free=same, contact=same))
    table, _, found = compare_candidates(
        env, [fixed, constant], "K=300", oracle_task(UNIT_MASS).headline, episodes=12, reps=200
    )
    assert [v.gap for v in found] == [False, False, False]
    a = table[table["label"] == "K=300"].drop(columns=["label", "kind"]).reset_index(drop=True)
    b = table[table["label"] == "constant schedule"].drop(columns=["label", "kind"]).reset_index(drop=True)
    assert a.equals(b)
    assert "no gap" in _verdict(found, "constant schedule", "success").sentence


def test_gap_verdict_threshold_direction_and_ci():
    fixed = np.full(40, 0.5)
    assert gap_verdict("success", fixed + 0.1, fixed, reps=200).gap  # +20 % exactly, CI [0.1, 0.1]
    below = gap_verdict("success", fixed + 0.09, fixed, reps=200)
    assert not below.gap and "below 20 %" in below.sentence
    # Lower is better for peak force: 30 % lower is a gap, 30 % higher is not.
    assert gap_verdict("peak_force", np.full(40, 7.0), np.full(40, 10.0), reps=200).gap
    assert not gap_verdict("peak_force", np.full(40, 13.0), np.full(40, 10.0), reps=200).gap
    # A large mean improvement whose CI includes 0 is no gap.
    noisy = fixed + np.where(np.arange(40) % 2 == 0, 3.0, -2.6)
    verdict = gap_verdict("success", noisy, fixed, reps=500)
    assert verdict.relative > GAP_THRESHOLD and verdict.diff_low < 0 and not verdict.gap
    # Pairs drop episodes undefined on either side (time to success of failures).
    partial = gap_verdict("time_to_success", [1.0, np.nan, 1.0, 1.0], [2.0, 2.0, np.nan, 2.0], reps=200)
    assert partial.n == 2 and partial.gap
    with pytest.raises(OracleError, match=r"^paired values need the same episodes, got \(3,\) and \(2,\)$"):
        gap_verdict("success", [1, 0, 1], [1, 0])


def test_search_space_round_trips_the_hand_schedule(env):
    space = SearchSpace.for_env(env, oracle_task(UNIT_MASS))
    layout = env.unwrapped.layout
    fixed = {key: np.asarray(getattr(layout.fixed, key)) for key in ("K", "damping_ratio", "M")}
    hand = hand_schedule(env)
    x = space.encode(hand, fixed, axis_groups(env))
    assert sorted(x) == sorted(space.names) and all(0.0 <= v <= 1.0 for v in x.values())
    back = space.decode(x)
    for phase in ("free", "contact"):
        assert getattr(back, phase).K["axis"] == pytest.approx(getattr(hand, phase).K["axis"], rel=1e-12)
        assert getattr(back, phase).damping_ratio["axis"] == pytest.approx(1.0, rel=1e-12)
    assert back.force_gain == pytest.approx(hand.force_gain) and back.force_ref == pytest.approx(hand.force_ref)


@pytest.mark.slow
def test_run_oracle_writes_the_run_directory_and_respects_the_budget(tmp_path):
    grid = Grid(K={"axis": (100.0, 300.0, 3000.0)}, damping_ratio=(1.0,))
    settings = smoke_settings(UNIT_MASS, grid=grid, search_budget=300, reps=100)
    results = run_oracle(settings, tmp_path)
    for name in (
        "metrics.csv",
        "summary.csv",
        "gaps.csv",
        "grid.csv",
        "search.csv",
        "results.json",
        "bars.png",
        "gains_vs_force.png",
        "report.md",
        "report.html",
    ):
        assert (tmp_path / name).is_file(), name
    steps = results["settings"]["env_steps"]
    per_trial = settings.search_episodes * 60  # UnitMass episodes run 60 steps unless terminated early
    assert settings.search_budget <= steps["search"] < settings.search_budget + per_trial
    assert steps["evaluation"] <= 3 * settings.episodes * 60
    assert set(results["gap"]) == set(oracle_task(UNIT_MASS).headline)
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["best_schedule"] in ("hand schedule", saved["configurations"][2]["label"])
    assert "Headline table" in (tmp_path / "report.md").read_text()


def test_bad_input_gives_typed_errors(tmp_path):
    with pytest.raises(UnknownTaskError, match=r"^unknown contact task 'impedance_gym/Reach-v0'; the oracle runs on"):
        OracleSettings("impedance_gym/Reach-v0")
    with pytest.raises(OracleError, match=r"^episodes must be an integer in \[1, 1000\], got 0$"):
        OracleSettings(UNIT_MASS, episodes=0)
    with pytest.raises(OracleError, match=r"^gains must be variable_k, variable_kd or variable_full, got 'fixed'$"):
        OracleSettings(UNIT_MASS, gains="fixed")
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(OutputDirError, match=r"^cannot write to output directory '.*file/out': Not a directory$"):
        check_out_dir(blocker / "out")
    env = gym.make(UNIT_MASS, gains="fixed")
    try:
        with pytest.raises(ScheduleError, match=r"^a gain schedule needs a variable gains mode, got gains='fixed'$"):
            ScheduledPolicy(env, None)
    finally:
        env.close()


@pytest.mark.slow
def test_cli_bad_input_is_one_line_exit_2(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    bad_count = "impedance-gym oracle: episodes must be an integer in [1, 1000], got 0"
    cases = {
        ("--env", "nope"): "impedance-gym oracle: unknown contact task 'nope'; the oracle runs on",
        ("--env", UNIT_MASS, "--episodes", "0"): bad_count,
        ("--env", UNIT_MASS, "--out", str(blocker / "out")): "impedance-gym oracle: cannot write to output directory",
    }
    for args, message in cases.items():
        out = () if "--out" in args else ("--out", str(tmp_path / "run"))
        result = run_cli("oracle", *args, *out)
        assert result.returncode == 2, result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(message), result.stderr


def test_fixed_gains_policy_passes_reset_to_a_stateful_baseline(env):
    # PegInHole's scripted insertion keeps its phase between steps; a fixed-gain candidate must restart it.
    from impedance_gym.policies import FixedGainsPolicy

    class Counting:
        resets = 0

        def reset(self):
            self.resets += 1

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros(3), None

    inner = Counting()
    policy = FixedGainsPolicy(inner, env.unwrapped.layout, K=300.0)
    policy.reset()
    policy.reset()
    assert inner.resets == 2


@pytest.mark.slow
def test_cli_smoke_run_prints_the_verdicts_and_writes_the_report(tmp_path):
    result = run_cli("oracle", "--env", UNIT_MASS, "--smoke", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    verdicts = [line for line in result.stdout.splitlines() if line.startswith("- ")]
    assert [line.split(" ")[1] for line in verdicts] == list(oracle_task(UNIT_MASS).headline)
    assert all("**" not in line and (": gap." in line or ": no gap" in line) for line in verdicts)
    assert f"report: {tmp_path}/report.md" in result.stdout
    assert json.loads((tmp_path / "results.json").read_text())["settings"]["episodes_per_configuration"] == 5


def test_objectives_are_lexicographic_then_return():
    from impedance_gym.eval.oracle import selection_score

    assert OracleSettings(UNIT_MASS).objectives == ("success",)
    assert OracleSettings(UNIT_MASS, objective="peak_force").objectives == ("peak_force",)
    with pytest.raises(OracleError, match=r"^objective must be a ranked metric of \[.*\], got 'mean_force'$"):
        OracleSettings(UNIT_MASS, objective=("success", "mean_force"))
    with pytest.raises(OracleError, match=r"^search_metric must be a ranked metric of \[.*\], got 'stiffness_std'$"):
        OracleSettings(UNIT_MASS, search_metric="stiffness_std")
    assert OracleSettings(UNIT_MASS, search_metric="peak_force").search_metric == "peak_force"
    rows = [{"success": 1.0, "peak_force": 20.0, "return": 5.0}, {"success": 0.0, "peak_force": 10.0, "return": 1.0}]
    # Lower peak force is better: it enters negated; the return comes last.
    assert selection_score(rows, ("success", "peak_force")) == (0.5, -15.0, 3.0)
    softer = [{**r, "peak_force": r["peak_force"] - 5.0, "return": 0.0} for r in rows]
    assert selection_score(softer, ("success", "peak_force")) > selection_score(rows, ("success", "peak_force"))
    assert selection_score(softer, ("success",)) < selection_score(rows, ("success",))  # same success: return decides


def test_grid_override_replaces_only_the_groups_it_names(env):
    base = default_grid(env)
    override = GridOverride(K=dict([parse_group_values("axis=50,500")]), damping_ratio=(0.7, 1.4))
    grid = override.over(base, list(axis_groups(env)))
    assert grid.K == {"axis": (50.0, 500.0)} and grid.damping_ratio == (0.7, 1.4) and grid.size() == 4
    assert GridOverride(damping_ratio=(2.0,)).over(base, ["axis"]).K == base.K
    with pytest.raises(GridError, match=r"^grid K group 'vertical' is not one of \['axis'\]$"):
        GridOverride(K={"vertical": (100.0,)}).over(base, ["axis"])
    with pytest.raises(GridError, match=r"^grid M\* values need gains='variable_full'$"):
        GridOverride(M={"axis": (1.0,)}).over(base, ["axis"])
    with pytest.raises(GridError, match=r"^grid entry must be GROUP=V1,V2,... with positive numbers, got 'axis=1,-2'$"):
        parse_group_values("axis=1,-2")
    with pytest.raises(GridError, match=r"^grid entry must be GROUP=V1,V2,... with positive numbers, got 'axis'$"):
        parse_group_values("axis")
    with pytest.raises(GridError, match=r"^grid zeta values must be positive numbers, got \[0.0\]$"):
        GridOverride(damping_ratio=(0.0,))
    with pytest.raises(GridError, match=r"^grid K group 'axis' is not one of \['lateral', 'vertical', 'rotation'\]$"):
        OracleSettings("impedance_gym/Door-v0", grid=GridOverride(K={"axis": (1.0,)}))


@pytest.mark.slow
def test_cli_grid_and_env_kwarg_reach_the_run(tmp_path):
    result = run_cli(
        "oracle", "--env", UNIT_MASS, "--smoke", "--grid-K", "axis=80,800", "--grid-zeta", "1.0",
        "--env-kwarg", "surface_noise=0.0", "--out", str(tmp_path),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    settings = json.loads((tmp_path / "results.json").read_text())["settings"]
    assert settings["grid"]["K"] == {"axis": [80.0, 800.0]} and settings["grid"]["damping_ratio"] == [1.0]
    assert settings["grid_points"] == 2 and settings["env_kwargs"] == {"surface_noise": 0.0}
    bad = run_cli("oracle", "--env", UNIT_MASS, "--grid-K", "lateral=100", "--smoke", "--out", str(tmp_path / "b"))
    assert bad.returncode == 2 and bad.stderr.strip() == (
        "impedance-gym oracle: grid K group 'lateral' is not one of ['axis']"
    ), bad.stderr
    assert not (tmp_path / "b").exists()  # refused before anything is written


@pytest.mark.slow
def test_an_oracle_run_reads_back_and_evaluates_as_it_was_judged(tmp_path):
    from impedance_gym.eval.configs.configuration import OracleConfiguration, oracle_configurations
    from impedance_gym.eval.oracle import oracle_run
    from impedance_gym.eval.stats.metrics import episode_metrics
    from impedance_gym.policies import rollout

    settings = smoke_settings(UNIT_MASS, episodes=3, select_episodes=2, search_episodes=1, search_budget=120)
    results = run_oracle(settings, tmp_path)
    _, best_fixed, best_schedule = oracle_run(tmp_path)
    assert best_fixed.describe() == results["configurations"][0]
    assert best_schedule.label == results["best_schedule"]
    assert Candidate.from_description(best_schedule.describe()).describe() == best_schedule.describe()
    fixed_config, schedule_config = oracle_configurations(UNIT_MASS, str(tmp_path))
    assert (fixed_config.gains, schedule_config.gains) == ("fixed", "scheduled")
    # Run again through the eval configuration, the episodes reproduce the oracle's own evaluation rows.
    for config, candidate in ((fixed_config, best_fixed), (schedule_config, best_schedule)):
        policy, env = config.build()
        try:
            returns = [episode_metrics(r)["return"] for r in rollout(policy, env, [settings.seeds[0]], 3)]
        finally:
            env.close()
        expected = [row["return"] for row in results["episodes"] if row["label"] == candidate.label]
        np.testing.assert_allclose(returns, expected, rtol=1e-12)
    with pytest.raises(OracleError, match=r"^no oracle run in '.*nowhere' \(results.json missing or unreadable\)$"):
        oracle_run(tmp_path / "nowhere")
    with pytest.raises(ValueError, match=r"^oracle run '.*' was on 'impedance_gym/UnitMass-v0', not 'x'$"):
        oracle_configurations("x", str(tmp_path))
    assert isinstance(fixed_config, OracleConfiguration)
