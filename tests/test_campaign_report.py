"""eval.campaign.report: the generated section's numbers on an evaluation with known answers, the markers it
rewrites between, and its errors (checked before any evaluation runs)."""

from pathlib import Path

import pandas as pd
import pytest

from impedance_gym.eval.campaign import report as campaign_report
from impedance_gym.eval.campaign.report import (
    CampaignReportError,
    CampaignSpec,
    campaign_specs,
    regenerate,
    replace_section,
    section,
)
from impedance_gym.eval.stats.statistics import summarize
from impedance_gym.policies.artifacts import pretrained_root

AGENT = "unitmass_v1_ppo_variable_kd_seed2_2M"  # a shipped agent: the section lists its command.txt


def _evaluation(folder: Path) -> CampaignSpec:
    # Four paired episodes: best fixed succeeds in 2, the schedule in 4, the agent in 3 (episodes 0, 1, 2).
    success = {
        "oracle best fixed (K_axis=448.1)": [0, 0, 1, 1],
        "oracle hand schedule": [1, 1, 1, 1],
        f"{AGENT} (variable_kd)": [1, 1, 1, 0],
        f"{AGENT} (variable_kd) K=448.1 (medium)": [0, 0, 0, 0],
    }
    rows = [
        dict(label=label, seed=20, episode=i, success=float(v), peak_force=10.0 + i)
        for label, values in success.items()
        for i, v in enumerate(values)
    ]
    table = pd.DataFrame(rows)
    table.to_csv(folder / "metrics.csv", index=False)
    summarize(table, reps=200).to_csv(folder / "summary.csv", index=False)
    return CampaignSpec(
        name="t", env_id="impedance_gym/UnitMass-v1", agents=(AGENT,), runs=str(folder), oracle=str(folder),
        eval_out=str(folder), budget="a test budget", episodes=4, seeds=(20,),
    )  # fmt: skip


def test_the_section_gives_the_paired_difference_and_the_share_of_the_gap(tmp_path: Path) -> None:
    text = section("t", _evaluation(tmp_path), {"curves": "docs/c.png"})
    agent_row = next(line for line in text.splitlines() if line.startswith(f"| {AGENT} (variable_kd) |"))
    # paired: mean(agent - fixed) = (1 + 1 + 0 - 1) / 4 = +0.25; share: (0.75 - 0.5) / (1 - 0.5) = +0.50
    assert "+0.25 [" in agent_row and agent_row.endswith("| +0.50 |")
    assert "| oracle best fixed (K_axis=448.1) |" in text and "(reference) | +0.00 |" in text
    assert "K=448.1 (medium)" not in text  # the fixed-level ablation is left to the eval's report
    assert (pretrained_root() / AGENT / "command.txt").read_text().strip() in text
    assert (
        "![curves](c.png)" in text and "a test budget (env steps per agent, from their config.yaml: 2,000,000)" in text
    )


def test_an_evaluation_without_the_reference_is_an_error(tmp_path: Path) -> None:
    spec = _evaluation(tmp_path)
    table = pd.read_csv(tmp_path / "summary.csv")
    table[~table["label"].str.startswith("oracle best fixed")].to_csv(tmp_path / "summary.csv", index=False)
    with pytest.raises(CampaignReportError, match="oracle best fixed"):
        section("t", spec, {})


def test_replace_section_rewrites_between_the_markers_only() -> None:
    text = "head\n<!-- campaign-report t -->\nold\n<!-- /campaign-report t -->\ntail\n"
    assert (
        replace_section(text, "t", "new\n")
        == "head\n<!-- campaign-report t -->\nnew\n<!-- /campaign-report t -->\ntail\n"
    )
    for broken in (
        "head\n",
        text + "<!-- campaign-report t -->\n",
        "<!-- /campaign-report t -->\n<!-- campaign-report t -->\n",
    ):
        with pytest.raises(CampaignReportError, match="exactly one"):
            replace_section(broken, "t", "new")


def test_regenerate_checks_the_task_and_the_markers_before_evaluating(tmp_path: Path, monkeypatch) -> None:
    results = tmp_path / "results.md"
    results.write_text("no markers here\n")
    monkeypatch.setattr(
        "impedance_gym.eval.campaign.report.run_eval", lambda **kwargs: pytest.fail("the evaluation ran")
    )
    with pytest.raises(CampaignReportError, match="unknown campaign"):
        regenerate("NoSuchTask", results)
    with pytest.raises(CampaignReportError, match="exactly one"):
        regenerate(next(iter(campaign_specs())), results)
    assert results.read_text() == "no markers here\n"


def test_every_campaign_names_shipped_agents_and_disjoint_evaluation_seeds() -> None:
    for task, spec in campaign_specs().items():
        missing = [name for name in spec.agents if not (pretrained_root() / name / "config.yaml").is_file()]
        assert not missing, f"{task}: not shipped: {missing}"
        assert not {0, 1, 2} & set(spec.seeds), f"{task}: evaluation seeds overlap the oracle's (0, 1, 2)"
        assert (
            campaign_report.markers(task)[0]
            in (Path(__file__).resolve().parents[1] / "docs" / "results.md").read_text()
        ), task
