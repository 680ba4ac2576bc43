"""One command per task regenerates its campaign section of ``docs/results.md`` (issue 13).

``impedance-gym campaign-report TASK`` (``TASK`` a campaign name on a task card, :func:`campaign_specs`):

1. runs the campaign's ``impedance-gym eval`` (shipped agents, the oracle's best fixed gains and best schedule,
   the scripted baseline; n = episodes x seeds) unless its output folder already holds one (``--re-eval``
   runs it again);
2. writes the section between ``<!-- campaign-report TASK -->`` and ``<!-- /campaign-report TASK -->`` in
   the results file: the budget, the commands, a table of the headline metrics with 95 % CIs, each
   configuration's paired difference against the best fixed gains (:mod:`impedance_gym.eval.stats.paired`) and
   the share of the oracle's gap it closes, and three figures;
3. draws the figures into the results file's folder: learning curves with the oracle's lines
   (:func:`impedance_gym.eval.campaign.curves.plot_campaign`, from the campaign's training runs), and the eval's
   gains-against-contact figures (``profiles.png``, ``stiffness_vs_contact.png``).

It needs the campaign's training runs and oracle run on disk (the listed ``impedance-gym train`` and
``impedance-gym oracle`` commands make them). The verdicts around the section are written by hand.
"""

from __future__ import annotations

import re
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import pandas as pd

from ...control.exceptions import ImpedanceGymError
from ...envs.task_card import CampaignCard, TaskCard, campaigns
from ...policies.artifacts import pretrained_root
from ...policies.rollout import EpisodeRecord
from ..errors import OracleError
from ..report.pipeline import run_eval
from ..stats.metrics import METRICS
from ..stats.paired import paired_differences
from .curves import plot_campaign
from .demo import training_budget

HEADLINE = ("success", "return", "peak_force")
"""Columns of the section's table (``summary.csv`` metrics)."""
ABLATION = re.compile(r"\) K=\S+ \(\w+\)$")
"""An agent's row with its gains held at a fixed level (``eval --fixed-gains``): left to the eval's report."""


class CampaignReportError(OracleError):
    """An unknown task, a results file without the task's markers, or an evaluation that is missing a row."""


@dataclass(frozen=True)
class CampaignSpec(CampaignCard):
    """A task card's :class:`~impedance_gym.envs.task_card.CampaignCard` with its task's id."""

    env_id: str = ""

    @classmethod
    def of(cls, task: TaskCard, campaign: CampaignCard) -> CampaignSpec:
        """``campaign`` of ``task``."""
        return cls(**{field.name: getattr(campaign, field.name) for field in fields(campaign)}, env_id=task.id)

    def eval_argv(self) -> list[str]:
        """``impedance-gym eval`` arguments (after the subcommand): the command the section lists; :meth:`eval_kwargs`
        runs the same evaluation."""
        return [
            "--env", self.env_id, "--agents", *self.agents, "--oracle", self.oracle, "--baseline",
            "--fixed-gains", *self.fixed_levels, "--episodes", str(self.episodes),
            "--seeds", *map(str, self.seeds), "--workers", "2", "--out", self.eval_out,
        ]  # fmt: skip

    def eval_kwargs(self) -> dict[str, Any]:
        """:func:`~impedance_gym.eval.report.pipeline.run_eval` keyword arguments of :meth:`eval_argv`'s evaluation
        (the others at ``impedance-gym eval``'s defaults, which are run_eval's)."""
        return dict(
            env_id=self.env_id, agents=list(self.agents), oracle=[self.oracle], baseline=True,
            levels=list(self.fixed_levels), episodes=self.episodes, seeds=list(self.seeds), workers=2,
            out=Path(self.eval_out),
        )  # fmt: skip


def campaign_specs() -> dict[str, CampaignSpec]:
    """Campaign name -> its spec, for every campaign on a registered task card (the current campaign of each
    contact task with an oracle gap; older runs have hand-written history sections)."""
    return {campaign.name: CampaignSpec.of(task, campaign) for task, campaign in campaigns()}


def markers(task: str) -> tuple[str, str]:
    """The lines that open and close ``task``'s generated section."""
    return f"<!-- campaign-report {task} -->", f"<!-- /campaign-report {task} -->"


def replace_section(text: str, task: str, body: str) -> str:
    """``text`` with the part between ``task``'s markers replaced by ``body`` (the markers kept).

    Raises:
        CampaignReportError: the markers are missing, repeated or out of order.
    """
    start, end = markers(task)
    if text.count(start) != 1 or text.count(end) != 1 or text.index(start) > text.index(end):
        raise CampaignReportError(f"the results file needs exactly one {start!r} line followed by one {end!r} line")
    head, rest = text.split(start)
    _, tail = rest.split(end)
    return f"{head}{start}\n{body.strip()}\n{end}{tail}"


def _cell(summary: pd.DataFrame, label: str, metric: str) -> str:
    row = summary[(summary["label"] == label) & (summary["metric"] == metric)]
    if row.empty or pd.isna(row["mean"].iloc[0]):
        return "n/a"
    r = row.iloc[0]
    return f"{r['mean']:.3g} [{r['mean_low']:.3g}, {r['mean_high']:.3g}]"


def _gap_share(value: float, fixed: float, schedule: float) -> str:
    """How far ``value`` is along the way from the best fixed gains to the best schedule (1 = all the way)."""
    return "n/a" if schedule == fixed else f"{(value - fixed) / (schedule - fixed):+.2f}"


def section(task: str, spec: CampaignSpec, figures: dict[str, str]) -> str:
    """The Markdown of ``task``'s generated section, from ``spec.eval_out``'s ``summary.csv`` and ``metrics.csv``.

    Raises:
        CampaignReportError: the evaluation has no row for the oracle's best fixed gains or best schedule.
    """
    out = Path(spec.eval_out)
    summary, metrics = pd.read_csv(out / "summary.csv"), pd.read_csv(out / "metrics.csv")
    labels = [label for label in dict.fromkeys(summary["label"]) if not ABLATION.search(label)]
    reference = [label for label in labels if label.startswith(spec.reference)]
    schedule = [label for label in labels if label.startswith("oracle") and "schedule" in label]
    if len(reference) != 1 or not schedule:
        raise CampaignReportError(f"{out}: expected one {spec.reference!r} row and an oracle schedule row in {labels}")
    means = summary[summary["metric"] == spec.metric].set_index("label")["mean"]
    best = max if METRICS[spec.metric].higher_is_better else min
    fixed_level, schedule_level = means[reference[0]], best(means[label] for label in schedule)
    differences = paired_differences(metrics, spec.reference, spec.metric).set_index("label")
    commands = [f"impedance-gym eval {' '.join(_quoted(arg) for arg in spec.eval_argv())}"]
    for name in spec.agents:
        command = pretrained_root() / name / "command.txt"
        commands.insert(-1, command.read_text(encoding="utf-8").strip())
    lines = [
        f"*Generated by `impedance-gym campaign-report {task}`; edits here are overwritten.*",
        "",
        f"**Budget:** {spec.budget} ({_budgets(spec.agents)}). **Evaluation:** n = {spec.episodes * len(spec.seeds)} "
        f"episodes per configuration, seeds {', '.join(map(str, spec.seeds))} (episode i of seed s reset with "
        "1000 s + i), the same episodes for every row.",
        "",
        "```sh",
        *commands,
        "```",
        "",
        f"| configuration | {' | '.join(HEADLINE)} | {spec.metric} minus best fixed (paired, 95 % CI) "
        "| share of the oracle's gap |",
        "|---|" + "---|" * (len(HEADLINE) + 2),
    ]
    for label in labels:
        cells = [_cell(summary, label, metric) for metric in HEADLINE]
        if label in differences.index:
            d = differences.loc[label]
            mark = "**" if d["significant"] else ""
            paired = f"{mark}{d['diff']:+.3g} [{d['low']:+.3g}, {d['high']:+.3g}]{mark}"
        else:
            paired = "(reference)"
        share = _gap_share(means[label], fixed_level, schedule_level)
        lines.append(f"| {label} | {' | '.join(cells)} | {paired} | {share} |")
    lines += [
        "",
        f"Bold: the paired CI excludes 0. Share of the gap: ({spec.metric} - best fixed) / (best schedule - best "
        f"fixed), with best fixed {fixed_level:.3g} and best schedule {schedule_level:.3g} (the target: "
        f"{spec.target}). Rows of the agents with their gains held at a fixed level are in the eval's `report.md`.",
        "",
        *(f"![{caption}]({Path(path).name})\n" for caption, path in figures.items()),
    ]
    return "\n".join(lines).rstrip() + "\n"


def _quoted(arg: str) -> str:
    return f"'{arg}'" if any(c in arg for c in " {}[]'") else arg


def _budgets(agents: Sequence[str]) -> str:
    steps = sorted({training_budget(name)[1] for name in agents})
    return "env steps per agent, from their config.yaml: " + ", ".join(f"{s:,}" for s in steps)


def regenerate(
    task: str,
    results: Path | str = "docs/results.md",
    re_eval: bool = False,
    progress: bool | None = None,
    on_done: Callable[[str, list[EpisodeRecord]], None] | None = None,
) -> Path:
    """Evaluate ``task``'s campaign if needed, draw its figures beside ``results`` and rewrite its section.

    The evaluation is :func:`~impedance_gym.eval.report.pipeline.run_eval` with :meth:`CampaignSpec.eval_kwargs`
    (``progress`` and ``on_done`` passed on), over an existing ``eval_out`` when it runs again.

    Raises:
        CampaignReportError: an unknown task, missing markers (checked before anything runs), or a failed eval
            (with the eval's message).
    """
    specs = campaign_specs()
    if task not in specs:
        raise CampaignReportError(f"unknown campaign {task!r}; expected one of {sorted(specs)}")
    spec, results = specs[task], Path(results)
    text = results.read_text(encoding="utf-8")
    replace_section(text, task, "")  # the markers, checked before the minutes of evaluation
    out = Path(spec.eval_out)
    if re_eval or not (out / "metrics.csv").is_file():
        try:
            run_eval(**spec.eval_kwargs(), overwrite=out.exists(), progress=progress, on_done=on_done)
        except (ImpedanceGymError, ValueError) as error:
            raise CampaignReportError(f"impedance-gym eval for {task!r} failed: {error}") from error
    docs = results.parent
    curves = docs / f"campaign_{task}_{spec.metric}.png"
    plot_campaign(spec.runs, spec.oracle, curves, spec.metric, f"{spec.env_id}: learned against fixed gains")
    figures = {"learning curves of every agent, with the oracle's best fixed gains and best schedule": str(curves)}
    for name, caption in (
        ("profiles.png", "gains and force over one episode, each family's best configuration"),
        ("stiffness_vs_contact.png", "K* against contact force, every evaluation step of the learned agents"),
    ):
        target = docs / f"campaign_{task}_{name}"
        shutil.copyfile(out / name, target)
        figures[caption] = str(target)
    results.write_text(replace_section(text, task, section(task, spec, figures)), encoding="utf-8")
    return results
