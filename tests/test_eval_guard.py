"""eval --guard: every configuration again with passivity='tank', and the report's "Passivity guard" section."""

import json

import numpy as np
import pandas as pd
import pytest

from impedance_gym.cli import main
from impedance_gym.eval.configs.configuration import AgentConfiguration, ScriptedConfiguration
from impedance_gym.eval.report.guard import (
    GUARD_METRICS,
    GUARD_SUFFIX,
    guard_comparison,
    guard_configurations,
    guard_problem,
    report_blocks,
)
from impedance_gym.eval.report.pipeline import run_eval
from impedance_gym.eval.report.render import render
from impedance_gym.eval.stats.metrics import EpisodeRecord

REACH = "impedance_gym/Reach-v0"


def test_guard_configurations_carry_the_tank_and_keep_everything_else():
    configs = [
        AgentConfiguration("agent", "runs/x", agent_gains="variable_kd"),
        ScriptedConfiguration("scripted K=100 (low)", REACH, 100.0, "low", (("mass_scale", 1.2),)),
        ScriptedConfiguration("already", REACH, env_kwargs=(("passivity", "none"), ("tank_capacity", 1.0))),
    ]
    guarded = guard_configurations(configs)
    assert [c.label for c in guarded] == [c.label + " +tank" for c in configs]
    for old, new in zip(configs, guarded, strict=True):
        assert dict(new.env_kwargs)["passivity"] == "tank"
        assert {k: v for k, v in new.env_kwargs if k != "passivity"} == {
            k: v for k, v in old.env_kwargs if k != "passivity"
        }
        assert (new.kind, new.source, new.fixed_K, new.level, new.gains) == (
            old.kind, old.source, old.fixed_K, old.level, old.gains
        )  # fmt: skip
    assert dict(guarded[2].env_kwargs)["tank_capacity"] == 1.0


def test_guard_needs_an_env_with_a_passivity_option():
    assert guard_problem(REACH) == ""
    assert "UnitMass-v0 has none" in guard_problem("impedance_gym/UnitMass-v0")
    assert guard_problem("impedance_gym/NoSuchEnv-v0")
    with pytest.raises(ValueError, match="passivity option"):
        run_eval("impedance_gym/UnitMass-v0", [], True, [], 1, [0], "/nonexistent/never-made", guard=True)


def test_cli_rejects_guard_on_unit_mass_before_running(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["eval", "--env", "impedance_gym/UnitMass-v0", "--baseline", "--guard", "--out", str(out)])
    assert code == 2
    assert "--guard needs an env with a passivity option" in capsys.readouterr().err
    assert not out.exists()


def _record(final_tank=None):
    extras = {} if final_tank is None else {"tank_energy": np.array([0.25, final_tank])}
    return EpisodeRecord(dt=0.05, rewards=np.zeros(2), force=np.zeros(2), success=np.zeros(2), extras=extras)


def test_comparison_finds_a_significant_change_and_says_when_there_is_none():
    rows = []
    for label, peak in (("a", 10.0), ("a +tank", 5.0), ("b", 7.0), ("b +tank", 7.0)):
        for episode in range(20):
            noise = 0.1 * np.sin(episode)
            rows.append(dict(label=label, seed=0, episode=episode, success=1.0, peak_force=peak + noise,
                             energy=3.0 + noise))  # fmt: skip
    table = pd.DataFrame(rows)
    records = {"a +tank": [_record(0.0)] * 20, "b +tank": [_record(0.3)] * 20}
    configs = [ScriptedConfiguration("a", REACH), ScriptedConfiguration("b", REACH)]
    configs += guard_configurations(configs)
    result = guard_comparison(table, records, configs, reps=300)
    assert [(r["configuration"], r["metric"]) for r in result["rows"]] == [
        (c, m) for c in ("a", "b") for m in GUARD_METRICS
    ]
    peak = {r["configuration"]: r for r in result["rows"] if r["metric"] == "peak_force"}
    assert peak["a"]["significant"] and not peak["b"]["significant"]
    assert peak["a"]["difference"] == pytest.approx(-5.0) and peak["a"]["n_pairs"] == 20
    assert "peak_force improves" in result["sentences"][0]
    assert "no significant change" in result["sentences"][1]
    assert result["summary"] == "The passivity guard changes a metric significantly for: a."
    tank = {t["configuration"]: t for t in result["tank"]}
    assert tank["a"]["ran_empty"] == 1.0 and tank["b"]["ran_empty"] == 0.0
    assert tank["b"]["final_energy"] == pytest.approx(0.3)

    # spread across episodes larger than the change: the means' CIs overlap, the paired difference does not
    rows = []
    for label, shift in (("a", 0.0), ("a +tank", 2.0), ("b", 0.0), ("b +tank", 0.001)):
        for episode in range(20):
            spread = 20.0 * np.sin(3.0 * episode)
            rows.append(dict(label=label, seed=0, episode=episode, success=1.0, peak_force=100.0 + spread + shift,
                             energy=3.0))  # fmt: skip
    paired = guard_comparison(pd.DataFrame(rows), records, configs, reps=300)
    peak = {r["configuration"]: r for r in paired["rows"] if r["metric"] == "peak_force"}
    assert peak["a"]["on_low"] < peak["a"]["off_high"], "the unpaired CIs overlap"
    assert peak["a"]["significant"], "a consistent +2 N (2 % of 100 N) change is found by pairing"
    assert not peak["b"]["significant"], "a consistent +0.001 N change is below the smallest relevant effect"

    same = table[table["label"].isin(["b", "b +tank"])]
    quiet = guard_comparison(same, records, configs, reps=300)
    assert quiet["summary"].startswith("The passivity guard changes nothing significant")
    markdown, _ = render(report_blocks(quiet))
    assert "## Passivity guard" in markdown and "| b | peak_force (N) |" in markdown


@pytest.mark.slow
def test_smoke_guard_run_on_reach_with_the_scripted_baseline(tmp_path):
    out = tmp_path / "guard"
    results = run_eval(REACH, [], True, [], episodes=2, seeds=[0], out=out, reps=200, guard=True)
    labels = [c["label"] for c in results["configurations"]]
    assert labels == ["scripted default K (default)", "scripted default K (default)" + GUARD_SUFFIX]
    assert dict(map(tuple, results["configurations"][1]["env_kwargs"]))["passivity"] == "tank"
    guard = results["guard"]
    assert {r["metric"] for r in guard["rows"]} == set(GUARD_METRICS)
    assert all(r["n_off"] == r["n_on"] == r["n_pairs"] == 2 for r in guard["rows"])
    assert np.isfinite(guard["tank"][0]["final_energy"]) and 0.0 <= guard["tank"][0]["final_energy"] <= 0.5
    report = (out / "report.md").read_text()
    section = report.split("## Passivity guard", 1)[1]
    for metric in ("success (fraction)", "peak_force (N)", "energy (J)"):
        assert f"| scripted default K (default) | {metric} |" in section
    assert "scripted default K (default) +tank |" in section  # the tank table
    assert guard["summary"] in section
    assert json.loads((out / "results.json").read_text())["guard"]["summary"] == guard["summary"]
    assert "Passivity guard" in (out / "report.html").read_text()
