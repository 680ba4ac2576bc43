"""Per-robot gain limits: the default bounds and rate limits, and the inertia floor they meet on each arm.

``impedance-gym gain-limits`` (:func:`print_report`) prints the tables of
``docs/stability.md`` (measured, not typed in): for each robosuite arm that
loads, the eigenvalue range of its own inertia at the start pose (Lambda in
Cartesian space, M(q) in joint space) over a few seeded resets; the coupling
``c = lambda_max(D^-1/2 Lambda D^-1/2)`` of each block (D its diagonal), which
sets where :func:`~impedance_gym.control.stability.apply_inertia_floor` raises a
relative M* = r D (for r < floor * c); and the part of the default ratio bounds
the floor leaves the inertia action.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..control import operational_space_inertia
from ..control.exceptions import ImpedanceGymError
from ..control.stability import DEFAULT_INERTIA_FLOOR
from .action_space import DEFAULT_GAIN_RATE_LIMIT, GAIN_KEYS
from .robosuite_env import CARTESIAN_BOUNDS, CARTESIAN_FIXED, INERTIA_RATIO_BOUNDS, JOINT_BOUNDS, JOINT_FIXED

INERTIA_HIGH = INERTIA_RATIO_BOUNDS[1]

ROBOTS: tuple[str, ...] = ("Panda", "Sawyer", "IIWA", "UR5e", "Kinova3")
"""robosuite 1.5.2's single arms (all five load here)."""


class NoRobotLoadsError(ImpedanceGymError, ValueError):
    """None of the robots asked for loads (each one's reason is printed)."""


@dataclass(frozen=True)
class InertiaRange:
    """One robot's own inertia at the start pose, over the resets measured.

    Attributes:
        robot: robosuite name.
        joints: arm joints n.
        translation: (smallest, largest) eigenvalue of Lambda's translational block, kg.
        rotation: (smallest, largest) eigenvalue of Lambda's rotational block, kg·m².
        joint: (smallest, largest) eigenvalue of the joint-space M(q), kg·m².
        coupling: per block (``"translation"``, ``"rotation"``, ``"joint"``), the largest
            ``c = lambda_max(D^-1/2 B D^-1/2)`` of the block B over the resets (1 for a diagonal block).
    """

    robot: str
    joints: int
    translation: tuple[float, float]
    rotation: tuple[float, float]
    joint: tuple[float, float]
    coupling: dict[str, float] = dataclasses.field(default_factory=dict)

    def floor(self, ratio: float = DEFAULT_INERTIA_FLOOR) -> dict[str, float]:
        """The smallest isotropic M* the floor allows: ``ratio * lambda_max`` per block (kg, kg·m², kg·m²)."""
        return {name: ratio * getattr(self, name)[1] for name in ("translation", "rotation", "joint")}

    def ratio_floor(self, ratio: float = DEFAULT_INERTIA_FLOOR) -> dict[str, float]:
        """The smallest relative M* = r D (D = diag of the own inertia) the floor leaves alone: ``ratio * c``."""
        return {name: ratio * self.coupling[name] for name in ("translation", "rotation", "joint")}


def _span(values) -> tuple[float, float]:
    return float(np.min(values)), float(np.max(values))


def coupling(block: np.ndarray) -> float:
    """``lambda_max(D^-1/2 B D^-1/2)`` of an SPD block B (D its diagonal): by how much the floor's matrix
    bound exceeds its per-axis one for a diagonal M* proportional to D (1 if B is diagonal, <= dim)."""
    root = 1.0 / np.sqrt(np.diag(block))
    return float(np.linalg.eigvalsh(root[:, None] * block * root[None, :])[-1])


def measure_inertia(robot: str, env_id: str = "impedance_gym/Reach-v0", seeds: Sequence[int] = (0, 1, 2)):
    """:class:`InertiaRange` of ``robot`` at ``env_id``'s start pose after a reset with each seed."""
    import gymnasium as gym

    from . import register_envs

    register_envs()

    env = gym.make(env_id, robot=robot)
    try:
        arm = env.unwrapped.arm
        trans, rot, joint = [], [], []
        couplings: dict[str, list[float]] = {"translation": [], "rotation": [], "joint": []}
        for seed in seeds:
            env.reset(seed=seed)
            terms, kinematics = arm.dynamics.compute(arm.data.qpos[arm.qpos_ids], arm.data.qvel[arm.dof_ids])
            lam = operational_space_inertia(terms.mass_matrix, kinematics.jacobian)
            trans.append(np.linalg.eigvalsh(lam[:3, :3]))
            rot.append(np.linalg.eigvalsh(lam[3:, 3:]))
            joint.append(np.linalg.eigvalsh(terms.mass_matrix))
            for name, block in (("translation", lam[:3, :3]), ("rotation", lam[3:, 3:]), ("joint", terms.mass_matrix)):
                couplings[name].append(coupling(block))
        peak = {name: max(values) for name, values in couplings.items()}
        return InertiaRange(robot, arm.n, _span(trans), _span(rot), _span(joint), peak)
    finally:
        env.close()


def loop_decay_per_step(K: float, damping_ratio: float, M: float, control_freq: float = 20.0) -> float:
    """``2 zeta omega T``: the log-factor by which the designed loop's free energy decays over one policy step
    (``omega = sqrt(K*/M*)``, ``T = 1 / control_freq``); a per-step gain rate limit below it cannot
    out-pump the damper (``docs/stability.md``)."""
    return 2.0 * damping_ratio * math.sqrt(K / M) / control_freq


def _pair(low, high, i: int) -> str:
    lo, hi = np.broadcast_to(low, (6,))[i], np.broadcast_to(high, (6,))[i]
    return f"{lo:g} to {hi:g}"


def defaults_table() -> str:
    """Markdown: the default bounds, fixed gains and rate limits (the same for every robot)."""
    rate = DEFAULT_GAIN_RATE_LIMIT
    rows = ["| gain | block | bounds | fixed | rate limit per policy step |", "|---|---|---|---|---|"]
    units = {"K": ("N/m", "N·m/rad", "N·m/rad"), "damping_ratio": ("-", "-", "-"), "M": ("kg", "kg·m²", "kg·m²")}
    # M*'s bounds are ratios to the arm's own inertia per axis; its fixed value is absolute.
    bound_units = {**units, "M": ("x diag Λ", "x diag Λ", "x diag M(q)")}
    for key in GAIN_KEYS:
        low, high = CARTESIAN_BOUNDS[key]
        limit = (
            f"factor {math.exp(rate[key]):g} up or down (ln-change at most {rate[key]:.4g})"
            if key != "damping_ratio"
            else (f"+/- {rate[key]:g}")
        )
        for i, block in ((0, "Cartesian translation"), (3, "Cartesian rotation")):
            fixed = np.broadcast_to(CARTESIAN_FIXED[key], (6,))[i]
            j = 0 if i == 0 else 1
            bounds = f"{_pair(low, high, i)} {bound_units[key][j]}"
            rows.append(f"| {key} | {block} | {bounds} | {fixed:g} {units[key][j]} | {limit} |")
        jl, jh = JOINT_BOUNDS[key]
        bounds = f"{jl:g} to {jh:g} {bound_units[key][2]}"
        rows.append(f"| {key} | joint | {bounds} | {JOINT_FIXED[key]:g} {units[key][2]} | {limit} |")
    return "\n".join(rows)


def robot_table(ranges: Sequence[InertiaRange], ratio: float = DEFAULT_INERTIA_FLOOR) -> str:
    """Markdown: per robot and block, the own inertia's eigenvalue range, the coupling c, and the ratio range
    ``[max(low, ratio * c), high]`` of the default M* bounds that the inertia floor leaves the action (with
    the factor between its ends)."""
    bounds = {"translation": CARTESIAN_BOUNDS["M"], "rotation": CARTESIAN_BOUNDS["M"], "joint": JOINT_BOUNDS["M"]}
    rows = [
        "| robot | n | Λ translation (kg) | c | M* / diag Λ left | Λ rotation (kg·m²) | c | M* / diag Λ left | "
        "M(q) (kg·m²) | c | M* / diag M(q) left |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in ranges:
        floor = r.ratio_floor(ratio)
        cells = [r.robot, str(r.joints)]
        for name in ("translation", "rotation", "joint"):
            lo, hi = getattr(r, name)
            low, high = (float(np.min(b)) for b in bounds[name])
            start = max(low, floor[name])
            left = f"{start:.3g} to {high:g} (x{high / start:.2g})" if start < high else "none"
            cells += [f"{lo:.3g} to {hi:.3g}", f"{r.coupling[name]:.3g}", left]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def decay_table(own: InertiaRange, control_freq: float = 20.0) -> str:
    """Markdown: ``2 zeta omega T`` at the default fixed gains and at the bounds' softest corner (K* low, zeta
    low, M* at its high ratio times ``own``'s largest inertia eigenvalue per block), beside the default rate
    limit."""
    corner = f"softest corner (K* low, zeta low, M* {INERTIA_HIGH:g} x {own.robot}'s largest Λ)"
    rows = [f"| space, block | at the fixed gains | {corner} | default ln-rate |", "|---|---|---|---|"]
    rate = max(DEFAULT_GAIN_RATE_LIMIT["K"], DEFAULT_GAIN_RATE_LIMIT["M"])
    cases = [
        ("Cartesian translation", CARTESIAN_FIXED, CARTESIAN_BOUNDS, 0, own.translation[1]),
        ("Cartesian rotation", CARTESIAN_FIXED, CARTESIAN_BOUNDS, 3, own.rotation[1]),
        ("joint", JOINT_FIXED, JOINT_BOUNDS, 0, own.joint[1]),
    ]
    for name, fixed, bounds, i, inertia in cases:

        def at(value, i=i):
            return float(np.broadcast_to(value, (6,))[i])

        nominal = loop_decay_per_step(at(fixed["K"]), at(fixed["damping_ratio"]), at(fixed["M"]), control_freq)
        heavy = at(bounds["M"][1]) * inertia
        soft = loop_decay_per_step(at(bounds["K"][0]), at(bounds["damping_ratio"][0]), heavy, control_freq)
        rows.append(f"| {name} | {nominal:.3g} | {soft:.3g} | {rate:.3g} |")
    return "\n".join(rows)


def print_report(
    robots: Sequence[str] = ROBOTS, env_id: str = "impedance_gym/Reach-v0", seeds: Sequence[int] = (0, 1, 2)
) -> None:
    """Print the tables of ``docs/stability.md`` for ``robots`` at ``env_id``'s start pose after each seed's reset.

    A robot robosuite cannot build here is reported on its own line, not fatal.

    Raises:
        NoRobotLoadsError: none of ``robots`` loads (raised before any table is printed).
    """
    ranges = []
    for robot in robots:
        try:
            ranges.append(measure_inertia(robot, env_id, seeds))
        except Exception as error:  # a robot robosuite cannot build here is reported, not fatal
            print(f"{robot}: does not load ({type(error).__name__}: {error})")
    if not ranges:
        raise NoRobotLoadsError(f"none of the robots {list(robots)} loads")
    print(defaults_table(), end="\n\n")
    print(f"Start pose of {env_id}, seeds {list(seeds)}, inertia floor ratio {DEFAULT_INERTIA_FLOOR}:\n")
    print(robot_table(ranges), end="\n\n")
    print(decay_table(ranges[0]))
