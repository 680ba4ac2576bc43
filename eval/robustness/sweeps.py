"""Robustness sweeps: the main comparison re-run under increasing perturbation (``impedance-gym eval --sweep``).

A :class:`Sweep` is a named list of :class:`SweepPoint` s, each a size and the
``gym.make`` keyword overrides that produce it. At every point each
configuration of the comparison runs with the point's overrides merged into
its env kwargs (:func:`merge_env_kwargs`; for an agent they update the kwargs
it was trained with, :func:`impedance_gym.eval.configs.configuration.build`), over the same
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
percentile-bootstrap CI (:func:`impedance_gym.eval.stats.statistics.bootstrap_mean_ci`)
and the main comparison's significance rule (:func:`~impedance_gym.eval.stats.statistics.verdicts`:
CIs that do not overlap). "Holds up best" (:func:`holds_up_best`): compare the
worst-case means over the sweep's points of :data:`SWEEP_METRICS` in order
(by default the highest worst mean success, then the lowest worst mean peak
force, then the highest worst mean return), each in its metric's direction.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from ...envs.feedback import SensorRealism
from ..configs.configuration import Configuration
from ..records.run import evaluate

PHYSICS_STEP_S = 0.002
"""robosuite's physics step (500 Hz), s: the unit of ``SensorRealism.delay_steps``."""

ROBOSUITE_ENVS = ("Reach", "Wipe", "Door", "PegInHole")
"""Gymnasium names (no namespace or version) of the robosuite-backed envs: they take model and sensor kwargs."""

TORQUE_NOISE_RATIO = 0.1
"""F/T torque noise std (N·m) per newton of force noise std: the observation scales 20 N and 2 N·m alike."""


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
    columns of :func:`impedance_gym.eval.records.run.evaluate` (every metric of :data:`METRICS`).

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
