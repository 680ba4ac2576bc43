"""Robustness sweeps: the main comparison re-run under increasing perturbation (``impedance-gym eval --sweep``).

A :class:`Sweep` is a named list of :class:`SweepPoint` s, each a size and the
``gym.make`` keyword overrides that produce it. At every point each
configuration of the comparison runs with the point's overrides merged into
its env kwargs (:func:`merge_env_kwargs`; for an agent they update the kwargs
it was trained with, :func:`impedance_gym.eval.compare.build`), over the same
seeds as the main comparison and the first ``episodes`` episodes of each
(episode i of seed s is reset with seed ``1000 * s + i``), so every
configuration and every size meets the same episodes.

Sweeps (:data:`SWEEPS`; a point is chosen by its token, ``NAME=TOKEN,TOKEN``):

================  ==========================================================================================
``model_error``   the pinocchio model with every link's mass and inertia x 0.8, x 1.0 (nominal), x 1.2
                  (tokens: the factor), and x 1.0 with joint friction and damping left unmodelled
                  (token ``nofriction``). Robosuite envs only.
``ft_noise``      white noise on the wrist F/T reading: force std 0 (nominal), 0.5, 1, 2, 5 N per axis
                  (token: N), torque std a tenth of it in N·m (the observation's 20 N : 2 N·m scaling).
``ft_delay``      transport delay of the F/T reading: 0 (nominal), 2, 5, 10, 20 physics steps of 2 ms
                  (token: steps). Robosuite envs only.
``hole_error``    PegInHole's perception error of the hole position (``hole_position_noise``, std on x
                  and y, drawn once per episode): 0, 2 (the env's default, nominal), 5, 10 mm (token: mm).
================  ==========================================================================================

Sensor overrides are :class:`~impedance_gym.envs.feedback.SensorRealism`
fields merged into the configuration's own sensor; an agent's trained sensor
is not read (no training config sets one), so for an agent the sweep's sensor
replaces the default one.

Statistics per (sweep, point, configuration) and metric: the mean with its 95 %
percentile-bootstrap CI (:func:`impedance_gym.eval.statistics.bootstrap_mean_ci`)
and the main comparison's significance rule (:func:`~impedance_gym.eval.statistics.verdicts`:
CIs that do not overlap). "Holds up best" (:func:`holds_up_best`): compare the
worst-case means over the sweep's points of :data:`SWEEP_METRICS` in order
(by default the highest worst mean success, then the lowest worst mean peak
force, then the highest worst mean return), each in its metric's direction.
"""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..envs.feedback import SensorRealism
from .compare import Configuration
from .metrics import METRICS, sweep_metrics
from .run import evaluate
from .statistics import DEFAULT_REPS, Verdict, bootstrap_mean_ci, json_safe, verdicts

SWEEP_METRICS = tuple(m.name for m in sweep_metrics())
"""Metrics summarised and judged at each sweep point, in "holds up best" order (``Metric.sweep`` in
:data:`~impedance_gym.eval.metrics.METRICS`)."""

PLOTTED_METRICS = ("success", "peak_force")

PHYSICS_STEP_S = 0.002
"""robosuite's physics step (500 Hz), s: the unit of ``SensorRealism.delay_steps``."""

ROBOSUITE_ENVS = ("Reach", "Wipe", "Door", "PegInHole")
"""Gymnasium names (no namespace or version) of the robosuite-backed envs: they take model and sensor kwargs."""

TORQUE_NOISE_RATIO = 0.1
"""F/T torque noise std (N·m) per newton of force noise std: the observation scales 20 N and 2 N·m alike."""

SIGNIFICANCE_NOTE = (
    "At each size, a configuration wins a metric significantly when the 95 % bootstrap CI of its mean overlaps no "
    "other's (the main comparison's rule); otherwise the difference is not significant. A configuration holds up "
    "best when its worst mean success over the sweep's sizes is the highest (ties: lowest worst mean peak force, "
    "then highest worst mean return)."
)


@dataclass(frozen=True)
class SweepPoint:
    """One size of a sweep.

    Attributes:
        token: its name on the command line (``NAME=TOKEN``) and in the CSV's ``point`` column.
        label: its name in plots and tables, with units.
        size: the perturbation's size on the sweep's axis, in the sweep's ``unit``.
        overrides: ``gym.make`` keyword overrides; a ``"sensor"`` entry is a mapping of SensorRealism fields.
        nominal: the unperturbed point (the main comparison's conditions, or the env's default).
    """

    token: str
    label: str
    size: float
    overrides: tuple[tuple[str, Any], ...]
    nominal: bool = False


@dataclass(frozen=True)
class Sweep:
    """A named perturbation and its points.

    Attributes:
        name: the ``--sweep`` name.
        description: one sentence on what it changes.
        axis: the plots' x-axis label, with its unit.
        unit: the unit of :attr:`SweepPoint.size`.
        env_names: Gymnasium env names (no namespace or version) it applies to.
        points: the sizes run, in plotting order.
        numeric: sizes are plotted on a numeric axis (else one evenly spaced tick per point).
    """

    name: str
    description: str
    axis: str
    unit: str
    env_names: tuple[str, ...]
    points: tuple[SweepPoint, ...]
    numeric: bool = True


def _number(token: str, sweep: str) -> float:
    try:
        value = float(token)
    except ValueError:
        raise ValueError(f"sweep {sweep!r}: size {token!r} is not a number") from None
    if not np.isfinite(value):
        raise ValueError(f"sweep {sweep!r}: size {token!r} is not finite")
    return value


def model_error_point(token: str) -> SweepPoint:
    """``model_error`` point: a mass factor (pinocchio model, friction modelled) or ``"nofriction"``."""
    if token == "nofriction":
        overrides = (("model", "pinocchio"), ("mass_scale", 1.0), ("model_friction", False))
        return SweepPoint(token, "mass x1, friction unmodelled", 1.0, overrides)
    scale = _number(token, "model_error")
    if scale <= 0:
        raise ValueError(f"sweep 'model_error': mass factor must be positive, got {token!r}")
    overrides = (("model", "pinocchio"), ("mass_scale", scale), ("model_friction", True))
    return SweepPoint(token, f"mass x{scale:g}", scale, overrides, nominal=scale == 1.0)


def ft_noise_point(token: str) -> SweepPoint:
    """``ft_noise`` point: force noise std in N (torque std :data:`TORQUE_NOISE_RATIO` times it, N·m)."""
    std = _number(token, "ft_noise")
    if std < 0:
        raise ValueError(f"sweep 'ft_noise': noise std must be non-negative, got {token!r}")
    noise = (std,) * 3 + (std * TORQUE_NOISE_RATIO,) * 3
    return SweepPoint(token, f"{std:g} N", std, (("sensor", {"noise_std": noise}),), nominal=std == 0)


def ft_delay_point(token: str) -> SweepPoint:
    """``ft_delay`` point: delay in physics steps (2 ms each), a non-negative integer."""
    value = _number(token, "ft_delay")
    if value < 0 or value != int(value):
        raise ValueError(f"sweep 'ft_delay': delay must be a non-negative whole number of physics steps, got {token!r}")
    steps = int(value)
    label = f"{steps} steps ({steps * PHYSICS_STEP_S * 1e3:g} ms)"
    return SweepPoint(token, label, float(steps), (("sensor", {"delay_steps": steps}),), nominal=steps == 0)


HOLE_DEFAULT_NOISE_MM = 2.0
"""PegInHole-v0's default ``hole_position_noise``, mm (its nominal point)."""


def hole_error_point(token: str) -> SweepPoint:
    """``hole_error`` point: PegInHole's ``hole_position_noise`` in mm (the env accepts 0 to 20 mm)."""
    mm = _number(token, "hole_error")
    if not 0 <= mm <= 20:
        raise ValueError(f"sweep 'hole_error': hole position noise must be in [0, 20] mm, got {token!r}")
    return SweepPoint(token, f"{mm:g} mm", mm, (("hole_position_noise", mm / 1000.0),),
                      nominal=mm == HOLE_DEFAULT_NOISE_MM)  # fmt: skip


@dataclass(frozen=True)
class SweepKind:
    """How a sweep's points are made: its metadata, default tokens and point factory."""

    description: str
    axis: str
    unit: str
    env_names: tuple[str, ...]
    default_tokens: tuple[str, ...]
    make_point: Callable[[str], SweepPoint]
    numeric: bool = True


SWEEPS: dict[str, SweepKind] = {
    "model_error": SweepKind(
        "the law's model is pinocchio's with link masses and inertias scaled, or with joint friction and damping "
        "left unmodelled",
        "model error",
        "x",
        ROBOSUITE_ENVS,
        ("0.8", "1.0", "1.2", "nofriction"),
        model_error_point,
        numeric=False,
    ),
    "ft_noise": SweepKind(
        "white noise on the wrist F/T reading (force std per axis; torque std a tenth of it in N·m)",
        "F/T force noise std, N",
        "N",
        ROBOSUITE_ENVS,
        ("0", "0.5", "1", "2", "5"),
        ft_noise_point,
    ),
    "ft_delay": SweepKind(
        "transport delay of the wrist F/T reading, in 2 ms physics steps",
        "F/T delay, physics steps (2 ms)",
        "steps",
        ROBOSUITE_ENVS,
        ("0", "2", "5", "10", "20"),
        ft_delay_point,
    ),
    "hole_error": SweepKind(
        "error of the observed hole position (std on x and y, drawn once per episode)",
        "hole position error std, mm",
        "mm",
        ("PegInHole",),
        ("0", "2", "5", "10"),
        hole_error_point,
    ),
}
"""Sweep name -> how to build it (see the module docstring)."""


def env_name(env_id: str) -> str:
    """The Gymnasium name of an env id, without namespace or version: ``"impedance_gym/Reach-v0"`` -> ``"Reach"``."""
    from gymnasium.envs.registration import parse_env_id

    return parse_env_id(env_id)[1]


def parse_sweep(spec: str, env_id: str) -> Sweep:
    """The :class:`Sweep` of ``spec`` on ``env_id``: ``NAME`` (its default sizes) or ``NAME=TOKEN,TOKEN,...``.

    Raises:
        ValueError: an unknown name, a bad or repeated token, or an env the sweep does not apply to.
    """
    name, equals, tokens_text = spec.partition("=")
    if name not in SWEEPS:
        raise ValueError(f"unknown sweep {name!r}; sweeps: {sorted(SWEEPS)}")
    kind = SWEEPS[name]
    target = env_name(env_id)
    if target not in kind.env_names:
        raise ValueError(f"sweep {name!r} applies only to {[f'{n}-v0' for n in kind.env_names]}, not {env_id!r}")
    tokens = tuple(t.strip() for t in tokens_text.split(",")) if equals else kind.default_tokens
    if any(not t for t in tokens):
        raise ValueError(f"sweep {name!r}: empty size in {spec!r}")
    points = tuple(kind.make_point(t) for t in tokens)
    if len({p.label for p in points}) != len(points):
        raise ValueError(f"sweep {name!r}: repeated size in {spec!r}")
    return Sweep(name, kind.description, kind.axis, kind.unit, kind.env_names, points, kind.numeric)


def parse_sweeps(specs: Sequence[str], env_id: str) -> list[Sweep]:
    """:func:`parse_sweep` of each spec; a name given twice raises ValueError."""
    sweeps = [parse_sweep(spec, env_id) for spec in specs]
    names = [s.name for s in sweeps]
    if len(set(names)) != len(names):
        raise ValueError(f"each sweep may be given once, got {names}")
    return sweeps


def merge_env_kwargs(base: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` updated by ``overrides`` (a new dict); a ``"sensor"`` override is a mapping of
    :class:`SensorRealism` fields that updates the base's sensor (None, a SensorRealism or a mapping of fields).

    Raises:
        TypeError: a sensor override naming no SensorRealism field, or a base sensor of another type.
    """
    merged = dict(base)
    for key, value in overrides.items():
        if key == "sensor" and isinstance(value, Mapping):
            fields = {f.name for f in dataclasses.fields(SensorRealism)}
            unknown = sorted(set(value) - fields)
            if unknown:
                raise TypeError(f"sensor override fields must be among {sorted(fields)}, got {unknown}")
            current = merged.get("sensor")
            if current is None:
                current = SensorRealism()
            elif isinstance(current, Mapping):
                current = SensorRealism(**current)
            elif not isinstance(current, SensorRealism):
                raise TypeError(f"sensor must be a SensorRealism, a mapping or None, got {type(current).__name__}")
            merged["sensor"] = dataclasses.replace(current, **value)
        else:
            merged[key] = value
    return merged


def point_configurations(configs: Sequence[Configuration], point: SweepPoint) -> list[Configuration]:
    """Each configuration with the point's overrides merged into its ``env_kwargs`` (labels kept)."""
    overrides = dict(point.overrides)
    return [
        dataclasses.replace(config, env_kwargs=tuple(merge_env_kwargs(dict(config.env_kwargs), overrides).items()))
        for config in configs
    ]


def run_sweeps(
    configs: Sequence[Configuration],
    sweeps: Sequence[Sweep],
    seeds: Sequence[int],
    episodes: int,
    log: Callable[[str], None] | None = None,
    workers: int = 1,
) -> pd.DataFrame:
    """Run every configuration at every point of every sweep: one row per (sweep, point, configuration, seed,
    episode) with ``sweep``, ``point`` (token), ``point_label``, ``size`` (sweep unit), ``nominal`` and the
    columns of :func:`impedance_gym.eval.compare.evaluate` (every metric of :data:`METRICS`).

    Raises:
        ValueError: ``episodes`` < 1, or no configuration.
    """
    if episodes < 1:
        raise ValueError(f"sweep episodes must be at least 1, got {episodes}")
    if not configs:
        raise ValueError("no configuration to sweep")
    frames = []
    for sweep in sweeps:
        for point in sweep.points:
            if log is not None:
                log(f"sweep {sweep.name}: {point.label}")
            table, _ = evaluate(point_configurations(configs, point), list(seeds), episodes, workers=workers)
            table.insert(0, "nominal", point.nominal)
            table.insert(0, "size", point.size)
            table.insert(0, "point_label", point.label)
            table.insert(0, "point", point.token)
            table.insert(0, "sweep", sweep.name)
            frames.append(table)
    return pd.concat(frames, ignore_index=True)


def summarize_sweeps(table: pd.DataFrame, reps: int = DEFAULT_REPS) -> pd.DataFrame:
    """One row per (sweep, point, configuration, metric of :data:`SWEEP_METRICS`), in run order: sweep, point,
    point_label, size, nominal, label, gains, metric, unit, n, mean, mean_low, mean_high (95 % bootstrap CI)."""
    rows = []
    keys = ["sweep", "point", "point_label", "size", "nominal", "label", "gains"]
    for key, group in table.groupby(keys, sort=False):
        for name in SWEEP_METRICS:
            mean, low, high, n = bootstrap_mean_ci(group[name].to_numpy(dtype=float), reps)
            rows.append(dict(zip(keys, key, strict=True)) | dict(
                metric=name, unit=METRICS[name].unit, n=n, mean=mean, mean_low=low, mean_high=high,
            ))  # fmt: skip
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class SweepVerdict:
    """What one sweep shows.

    Attributes:
        sweep: its name.
        best: the configuration that holds up best (:func:`holds_up_best`), "" with fewer than two.
        worst_success: configuration -> its lowest mean success over the points.
        point_verdicts: (point label, verdict) per point and metric of :data:`SWEEP_METRICS`, in point order.
        not_significant: metric -> point labels where its best configuration does not win significantly.
        sentence: the plain-language statement.
    """

    sweep: str
    best: str
    worst_success: dict[str, float]
    point_verdicts: tuple[tuple[str, Verdict], ...]
    not_significant: dict[str, tuple[str, ...]]
    sentence: str


def _finite_means(rows: pd.DataFrame, metric: str) -> np.ndarray:
    values = rows.loc[rows["metric"] == metric, "mean"].to_numpy(dtype=float)
    return values[np.isfinite(values)]


def _rank_key(worst: tuple[float, ...]) -> tuple[float, ...]:
    """Worst-case means signed so that larger is better, in :data:`SWEEP_METRICS` order."""
    return tuple(METRICS[name].key(value) for name, value in zip(SWEEP_METRICS, worst, strict=True))


def holds_up_best(summary: pd.DataFrame) -> tuple[str, dict[str, tuple[float, ...]]]:
    """(label, label -> worst mean of each of :data:`SWEEP_METRICS`) over one sweep's points.

    Worst is in each metric's direction (:meth:`~impedance_gym.eval.metrics.Metric.worst`; NaN means skipped).
    The best compares the worst cases in :data:`SWEEP_METRICS` order (by default: highest worst success, then
    lowest worst peak force, then highest worst return).
    """
    worst = {
        label: tuple(METRICS[name].worst(_finite_means(group, name)) for name in SWEEP_METRICS)
        for label, group in summary.groupby("label", sort=False)
    }
    best = max(worst, key=lambda label: _rank_key(worst[label]))
    return best, worst


def sweep_verdict(summary: pd.DataFrame, sweep: Sweep, gains_of: Mapping[str, str]) -> SweepVerdict:
    """:class:`SweepVerdict` of one sweep from :func:`summarize_sweeps` rows (any sweeps; this one is picked)."""
    rows = summary[summary["sweep"] == sweep.name]
    labels = list(dict.fromkeys(rows["label"]))
    found: list[tuple[str, Verdict]] = []
    not_significant: dict[str, list[str]] = {name: [] for name in SWEEP_METRICS}
    for point in sweep.points:
        at = rows[rows["point"] == point.token]
        for verdict in verdicts(at, dict(gains_of)):
            found.append((point.label, verdict))
            if not verdict.significant:
                not_significant[verdict.metric].append(point.label)
    if len(labels) < 2:
        only = labels[0] if labels else "nothing"
        sentence = f"**{sweep.name}**: only one configuration ({only}), so there is nothing to compare."
        return SweepVerdict(sweep.name, "", {}, tuple(found), {k: tuple(v) for k, v in not_significant.items()},
                            sentence)  # fmt: skip
    best, worst = holds_up_best(rows)
    ranked = sorted(worst, key=lambda label: _rank_key(worst[label]), reverse=True)
    runner = ranked[1]

    def describe(label: str) -> str:
        units = {
            name: "" if METRICS[name].unit in ("-", "fraction") else f" {METRICS[name].unit}" for name in SWEEP_METRICS
        }
        return ", ".join(
            f"worst mean {name} {value:.4g}{units[name]}"
            for name, value in zip(SWEEP_METRICS, worst[label], strict=True)
        )

    sizes = ", ".join(p.label for p in sweep.points)
    if worst[best] == worst[runner]:
        tied = [label for label in ranked if worst[label] == worst[best]]
        head = f"**{sweep.name}** (sizes {sizes}): {', '.join(tied)} hold up equally ({describe(best)})."
    else:
        decided = next(
            name for name, a, b in zip(SWEEP_METRICS, worst[best], worst[runner], strict=True) if a != b
        )  # the first criterion that separates them
        head = (
            f"**{sweep.name}** (sizes {sizes}): **{best}** ({gains_of.get(best, '?')} gains) holds up best "
            f"({describe(best)}); next is {runner} ({describe(runner)}), decided on worst mean {decided}."
        )
    parts = [head]
    for name in SWEEP_METRICS:
        parts.append(_significance_sentence(name, [(label, v) for label, v in found if v.metric == name], sweep))
    success_at = SWEEP_METRICS.index("success") if "success" in SWEEP_METRICS else 0
    return SweepVerdict(sweep.name, best, {k: v[success_at] for k, v in worst.items()}, tuple(found),
                        {k: tuple(v) for k, v in not_significant.items()}, " ".join(parts))  # fmt: skip


def _significance_sentence(metric: str, point_verdicts: Sequence[tuple[str, Verdict]], sweep: Sweep) -> str:
    """Where ``metric``'s best configuration wins significantly, where not, and where all are equal."""
    same = [label for label, v in point_verdicts if not v.best]
    weak = [label for label, v in point_verdicts if v.best and not v.significant]
    strong = [label for label, v in point_verdicts if v.significant]
    if len(same) == len(sweep.points):
        return f"{metric}: every configuration has the same value at every size."
    pieces = []
    if strong:
        pieces.append(f"the best wins significantly at {', '.join(strong)}")
    if weak:
        pieces.append(f"differences are **not significant** at {', '.join(weak)}")
    if same:
        pieces.append(f"all are equal at {', '.join(same)}")
    if not point_verdicts:
        pieces.append("no data")
    return f"{metric}: " + "; ".join(pieces) + "."


def plot_sweep(summary: pd.DataFrame, sweep: Sweep, path: Path, metrics: Sequence[str] = PLOTTED_METRICS) -> Path:
    """Mean of each metric against the sweep's size, one line per configuration, 95 % bootstrap CIs as error bars
    and bands (learned gains solid, fixed dashed; markers only on a categorical axis); the nominal size is marked
    by a dotted line."""
    from .plots import _pyplot

    plt = _pyplot()
    rows = summary[summary["sweep"] == sweep.name]
    labels = list(dict.fromkeys(rows["label"]))
    positions = (
        np.array([p.size for p in sweep.points], dtype=float)
        if sweep.numeric
        else np.arange(len(sweep.points), dtype=float)
    )
    span = float(np.ptp(positions)) if len(positions) > 1 and np.ptp(positions) > 0 else 1.0
    jitter = 0.012 * span * (np.arange(len(labels)) - (len(labels) - 1) / 2)  # overlapping lines stay visible
    fig, axes = plt.subplots(1, len(metrics), figsize=(5.2 * len(metrics), 4.2), squeeze=False)
    for ax, name in zip(axes[0], metrics, strict=True):
        for i, label in enumerate(labels):
            mine = rows[(rows["label"] == label) & (rows["metric"] == name)].set_index("point")
            mine = mine.reindex([p.token for p in sweep.points])
            mean = mine["mean"].to_numpy(dtype=float)
            low, high = mine["mean_low"].to_numpy(dtype=float), mine["mean_high"].to_numpy(dtype=float)
            gains = str(mine["gains"].dropna().iloc[0]) if mine["gains"].notna().any() else ""
            color, style = f"C{i % 10}", "-" if gains == "learned" else "--"
            err = np.nan_to_num(np.abs(np.stack([mean - low, high - mean])))
            x = positions + jitter[i]
            # Categorical points (model_error) get no connecting lines or bands: no size lies between them.
            fmt = "o" + style if sweep.numeric else "o"
            ax.errorbar(x, mean, yerr=err, fmt=fmt, color=color, capsize=3, ms=4, label=label)
            if sweep.numeric:
                ax.fill_between(x, low, high, color=color, alpha=0.12, lw=0)
        for point, x in zip(sweep.points, positions, strict=True):
            if point.nominal:
                ax.axvline(x, color="k", lw=0.8, ls=":")
        if not sweep.numeric:
            ax.set_xticks(positions, [p.label for p in sweep.points], rotation=20, ha="right", fontsize=8)
        if name == "success":
            ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel(sweep.axis)
        ax.set_ylabel(METRICS[name].title)
        ax.set_title(f"{name}: mean, 95 % bootstrap CI")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    n = int(rows["n"].max()) if len(rows) else 0
    fig.suptitle(f"robustness: {sweep.name} (n ≤ {n} episodes per point; nominal dotted)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _cell(rows: pd.DataFrame, label: str, token: str, metric: str) -> str:
    row = rows[(rows["label"] == label) & (rows["point"] == token) & (rows["metric"] == metric)]
    if row.empty or int(row["n"].iloc[0]) == 0:
        return "-"
    r = row.iloc[0]
    return f"{r['mean']:.3g} [{r['mean_low']:.3g}, {r['mean_high']:.3g}]"


def metric_table(summary: pd.DataFrame, sweep: Sweep, metric: str) -> pd.DataFrame:
    """Configurations x points: mean [95 % CI] of ``metric`` (for the report)."""
    rows = summary[summary["sweep"] == sweep.name]
    labels = list(dict.fromkeys(rows["label"]))
    data = {
        point.label + (" (nominal)" if point.nominal else ""): [
            _cell(rows, label, point.token, metric) for label in labels
        ]
        for point in sweep.points
    }
    return pd.DataFrame(data, index=pd.Index(labels, name="configuration"))


def _file_stem(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def write_robustness(
    out: Path,
    configs: Sequence[Configuration],
    sweeps: Sequence[Sweep],
    seeds: Sequence[int],
    episodes: int,
    reps: int = DEFAULT_REPS,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run the sweeps and write ``robustness.csv``, ``robustness.json`` and ``robustness_<sweep>.png`` into ``out``;
    returns robustness.json's content (its ``"plots"`` are file names in ``out``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = run_sweeps(configs, sweeps, seeds, episodes, log)
    table.to_csv(out / "robustness.csv", index=False)
    summary = summarize_sweeps(table, reps)
    gains_of = {c.label: c.gains for c in configs}
    found = [sweep_verdict(summary, sweep, gains_of) for sweep in sweeps]
    plots = {}
    for sweep in sweeps:
        name = f"robustness_{_file_stem(sweep.name)}.png"
        plot_sweep(summary, sweep, out / name)
        plots[sweep.name] = name
    results = {
        "episodes_per_seed": episodes,
        "seeds": list(seeds),
        "episodes_per_point": episodes * len(seeds),
        "bootstrap_reps": reps,
        "significance_rule": SIGNIFICANCE_NOTE,
        "sweeps": [_sweep_json(s) for s in sweeps],
        "verdicts": [_verdict_json(v) for v in found],
        "summary": summary.to_dict(orient="records"),
        "plots": plots,
    }
    (out / "robustness.json").write_text(json.dumps(json_safe(results), indent=1, default=str))
    return results


def _sweep_json(sweep: Sweep) -> dict[str, Any]:
    points = [
        {"token": p.token, "label": p.label, "size": p.size, "nominal": p.nominal, "overrides": dict(p.overrides)}
        for p in sweep.points
    ]
    return {"name": sweep.name, "description": sweep.description, "axis": sweep.axis, "unit": sweep.unit,
            "points": points}  # fmt: skip


def _verdict_json(verdict: SweepVerdict) -> dict[str, Any]:
    points = [
        {"point": label, "metric": v.metric, "best": v.best, "significant": v.significant, "ties": list(v.ties),
         "sentence": v.sentence}
        for label, v in verdict.point_verdicts
    ]  # fmt: skip
    return {
        "sweep": verdict.sweep,
        "best": verdict.best,
        "worst_success": verdict.worst_success,
        "not_significant": {k: list(p) for k, p in verdict.not_significant.items()},
        "sentence": verdict.sentence,
        "points": points,
    }


def report_blocks(results: Mapping[str, Any], sweeps: Sequence[Sweep]) -> list[tuple[str, Any]]:
    """The report's "Robustness" section (blocks for :func:`impedance_gym.eval.report.render`) from
    :func:`write_robustness`'s results."""
    summary = pd.DataFrame(results["summary"])
    blocks: list[tuple[str, Any]] = [
        ("h2", "Robustness"),
        (
            "p",
            f"The same configurations, re-run at each size of each sweep over {results['episodes_per_seed']} episodes "
            f"of each evaluation seed {results['seeds']} (n = {results['episodes_per_point']} per configuration and "
            f"size, the same episodes everywhere). Per-episode rows: robustness.csv; summary: robustness.json. "
            + SIGNIFICANCE_NOTE,
        ),
    ]
    by_name = {v["sweep"]: v for v in results["verdicts"]}
    for sweep in sweeps:
        verdict = by_name[sweep.name]
        blocks += [
            ("p", f"**{sweep.name}**: {sweep.description}."),
            ("p", verdict["sentence"]),
            ("ul", [f"{p['point']}: {p['sentence']}" for p in verdict["points"]]),
        ]
        for name in PLOTTED_METRICS:
            blocks += [
                ("p", f"{METRICS[name].title}, mean [95 % CI]:"),
                ("table", metric_table(summary, sweep, name)),
            ]
        blocks.append(("img", results["plots"][sweep.name]))
    return blocks
