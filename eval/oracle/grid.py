"""The oracle's fixed-gain grid: values per axis group, the default grid of an env, and the user's overrides."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping, Sequence

import gymnasium as gym
import numpy as np

from ..errors import OracleError


@dataclasses.dataclass(frozen=True)
class Grid:
    """The fixed-gain grid: values per axis group (each (group, value) product is one candidate).

    Attributes:
        K: group -> K* values (N/m; N·m/rad for rotation).
        damping_ratio: zeta values, applied to every axis.
        M: group -> M* values, only in ``variable_full`` (empty: the env's fixed M*): kg on UnitMass, and on an arm
            whose M* bounds are relative (the default) ratios to diag Lambda, clipped to the bounds.
    """

    K: Mapping[str, tuple[float, ...]]
    damping_ratio: tuple[float, ...] = (1.0,)
    M: Mapping[str, tuple[float, ...]] = dataclasses.field(default_factory=dict)

    def points(self) -> list[dict[str, dict[str, float]]]:
        """Every grid point as ``{"K": {group: value}, "damping_ratio": {"all": value}, "M": {group: value}}``."""
        k_groups, m_groups = list(self.K), list(self.M)
        out = []
        for ks in itertools.product(*(self.K[g] for g in k_groups)):
            for zeta in self.damping_ratio:
                for ms in itertools.product(*(self.M[g] for g in m_groups)):
                    out.append(
                        {
                            "K": dict(zip(k_groups, ks, strict=True)),
                            "damping_ratio": {"all": zeta},
                            "M": dict(zip(m_groups, ms, strict=True)),
                        }
                    )
        return out

    def size(self) -> int:
        return len(self.points())


class GridError(OracleError):
    """A grid override that cannot be read or does not fit the env (unknown group, non-positive value)."""


def parse_group_values(spec: str) -> tuple[str, tuple[float, ...]]:
    """``"vertical=100,300,1000"`` -> ``("vertical", (100.0, 300.0, 1000.0))``.

    Raises:
        GridError: ``"grid entry must be GROUP=V1,V2,... with positive numbers, got 'x'"``.
    """
    group, sep, values = spec.partition("=")
    try:
        numbers = tuple(float(v) for v in values.split(","))
    except ValueError:
        numbers = ()
    if not sep or not group or not numbers or not all(np.isfinite(v) and v > 0 for v in numbers):
        raise GridError(f"grid entry must be GROUP=V1,V2,... with positive numbers, got {spec!r}")
    return group, numbers


@dataclasses.dataclass(frozen=True)
class GridOverride:
    """Grid values given by the user, laid over :func:`default_grid` at run time (a group or the zeta values left
    out keep the default grid's).

    Attributes:
        K: group -> K* values (N/m; N·m/rad for rotation).
        damping_ratio: zeta values (None: the default grid's).
        M: group -> M* values, ``variable_full`` only (kg, or ratios to diag Lambda where the bounds are relative).
    """

    K: Mapping[str, tuple[float, ...]] = dataclasses.field(default_factory=dict)
    damping_ratio: tuple[float, ...] | None = None
    M: Mapping[str, tuple[float, ...]] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        for key in ("K", "M"):
            for group, values in getattr(self, key).items():
                if not values or not all(np.isfinite(v) and v > 0 for v in values):
                    raise GridError(f"grid {key} values of {group!r} must be positive numbers, got {list(values)}")
        if self.damping_ratio is not None and (
            not self.damping_ratio or not all(np.isfinite(v) and v > 0 for v in self.damping_ratio)
        ):
            raise GridError(f"grid zeta values must be positive numbers, got {list(self.damping_ratio)}")

    def over(self, base: Grid, groups: Sequence[str]) -> Grid:
        """``base`` with these values in place of its own.

        Raises:
            GridError: a group not in ``groups``, or M* values outside ``variable_full`` (``base.M`` empty).
        """
        for key in ("K", "M"):
            for group in getattr(self, key):
                if group not in groups:
                    raise GridError(f"grid {key} group {group!r} is not one of {list(groups)}")
        if self.M and not base.M:
            raise GridError("grid M* values need gains='variable_full'")
        return Grid(
            K={**base.K, **self.K},
            damping_ratio=base.damping_ratio if self.damping_ratio is None else tuple(self.damping_ratio),
            M={**base.M, **self.M},
        )


def default_grid(env: gym.Env) -> Grid:
    """The grid used when none is given: 10 K* values log-spaced over the bounds (plus the default 300) and
    four zeta for UnitMass; 3 x 3 lateral and vertical K* at the default rotational K* for an arm (plus M* for
    ``variable_full``). The env's default fixed gains are always a grid point."""
    layout = env.unwrapped.layout
    full = layout.mode == "variable_full"
    if layout.gain_dim == 1:
        low, high = layout.bounds.K[0][0], layout.bounds.K[1][0]
        ks = tuple(sorted({*np.round(np.geomspace(low, high, 10), 1).tolist(), float(layout.fixed.K[0])}))
        return Grid(K={"axis": ks}, damping_ratio=(0.5, 1.0, 1.5, 2.0), M={"axis": (0.1, 1.0, 10.0)} if full else {})
    fixed = layout.fixed.K
    return Grid(
        K={
            "lateral": (150.0, float(fixed[0]), 1500.0),
            "vertical": (150.0, float(fixed[2]), 1500.0),
            "rotation": (float(fixed[3]),),
        },
        damping_ratio=(float(layout.fixed.damping_ratio[0]),),
        M={"lateral": (1.0, 5.0), "vertical": (1.0, 5.0)} if full else {},
    )
