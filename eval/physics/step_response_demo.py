"""Step-response demonstration: what ``impedance-gym demo`` runs until the evaluation of trained agents exists.

It pushes robosuite's simulated Panda (Lift scene, Cartesian law, MuJoCo
model) with a known 10 N force along world x and records the end effector at
every physics step. Each run is plotted beside the designed mass-spring-damper
``M* xdd + B* xd + K* x = F`` with ``K* = 500 N/m``, ``zeta = 0.3`` and
``B* = 2 zeta sqrt(K* M*)``, and a second-order model is fitted to it.

Runs:
- each target inertia M* (default 2 kg and 30 kg, both far from the arm's own
  apparent inertia along x, about 9.4 kg in this pose) with F/T-sensor
  feedback: the measured response should match the designed one;
- the first M* without force feedback (``ext_force_source="none"``). The
  closed loop is then ``M* xdd + B* xd + K* x = M* inv(Lambda) F``: the ratios
  of the gains survive (so the fitted wn and zeta look right), but the arm
  still feels like its own inertia Lambda and the push moves it by
  ``M*/Lambda`` of the designed deflection, off-axis too. This is why inertia
  shaping needs the measured wrench in the loop.

With a heavy M* the arm sticks near the second turning point (about 2.2 s at
30 kg): MuJoCo's joint dry friction (frictionloss 0.1 N·m on the Panda) is
compensated by a smooth model that vanishes at rest, and the law's torques
there are only ``Lambda/M*`` of the spring's residual force. With the
friction removed from the simulation the response follows the design to the end.

The apparent inertia and stiffness are identified from the fit as
``K_app = F / x_ss`` and ``M_app = K_app / wn²``.

Outputs in ``out_dir``: ``step_response.png``, ``summary.json``, ``summary.md``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

FORCE = 10.0
"""N, the push along world x."""
STIFFNESS = 500.0
"""K*, N/m, translational."""
DAMPING_RATIO = 0.3
ROTATIONAL_STIFFNESS = 50.0
"""N·m/rad."""
ROTATIONAL_INERTIA = 0.2
"""kg·m²."""
DEFAULT_INERTIAS = (2.0, 30.0)
"""kg, the translational M* of the runs with F/T feedback."""


@dataclasses.dataclass(frozen=True)
class DemoRun:
    """One configuration and what was measured.

    Attributes:
        label: legend text.
        inertia: M*, kg (translational).
        feedback: ``ext_force_source``.
        designed: designed wn (rad/s), zeta, static deflection x_ss (m), stiffness (N/m), inertia (kg).
        fitted: the same identified from the measured x response.
        arm_inertia_x: 1 / (J inv(M) J^T)_xx at the start pose, kg: the arm's own inertia against a pure x force.
        off_axis_max: largest |y| or |z| excursion, m.
        rms_residual: second-order fit error, m.
        clipped_steps: physics steps where a torque hit the actuator limit.
        time, x: the recorded response, s and m.
    """

    label: str
    inertia: float
    feedback: str
    designed: dict[str, float]
    fitted: dict[str, float]
    arm_inertia_x: float
    off_axis_max: float
    rms_residual: float
    clipped_steps: int
    time: np.ndarray
    x: np.ndarray

    @property
    def ratios(self) -> dict[str, float]:
        """Fitted over designed, per quantity."""
        return {key: self.fitted[key] / self.designed[key] for key in self.designed}

    def to_json(self) -> dict:
        return {
            "label": self.label,
            "inertia_kg": self.inertia,
            "ext_force_source": self.feedback,
            "designed": self.designed,
            "fitted": self.fitted,
            "ratio_fitted_over_designed": self.ratios,
            "arm_inertia_x_kg": self.arm_inertia_x,
            "off_axis_max_m": self.off_axis_max,
            "rms_residual_m": self.rms_residual,
            "clipped_steps": self.clipped_steps,
        }


def designed_response(inertia: float) -> dict[str, float]:
    """The designed mass-spring-damper along x for target inertia ``inertia`` (kg)."""
    return {
        "natural_frequency": math.sqrt(STIFFNESS / inertia),
        "damping_ratio": DAMPING_RATIO,
        "static_deflection": FORCE / STIFFNESS,
        "stiffness": STIFFNESS,
        "inertia": inertia,
    }


def run_step_response(inertia: float, feedback: str, seconds: float) -> DemoRun:
    """Push a freshly reset Panda with ``FORCE`` along x under M* = ``inertia`` and fit the response."""
    from ...control import ImpedanceGains
    from ...envs.impedance_arm import ArmControlConfig
    from ...envs.robosuite_adapter import make_impedance_arm, make_robosuite_env
    from .response import fit_second_order, record_step_response

    env = make_robosuite_env("Lift", initialization_noise=None)
    try:
        env.reset()
        arm = make_impedance_arm(
            env, ArmControlConfig(space="cartesian", model="mujoco", ext_force_source=feedback, inertia_floor=None)
        )  # free space: the contact-stability floor on M* would hide the shaping shown here
        terms, kinematics = arm.dynamics.compute(arm.data.qpos[arm.qpos_ids], arm.data.qvel[arm.dof_ids])
        lambda_inv = kinematics.jacobian @ np.linalg.solve(terms.mass_matrix, kinematics.jacobian.T)
        gains = ImpedanceGains.from_diagonal(
            [STIFFNESS] * 3 + [ROTATIONAL_STIFFNESS] * 3,
            DAMPING_RATIO,
            [inertia] * 3 + [ROTATIONAL_INERTIA] * 3,
        )
        arm.command((arm.target.position, arm.target.rotation), gains)  # hold the current pose
        response = record_step_response(arm, np.array([FORCE, 0, 0, 0, 0, 0]), seconds=seconds)
        x = response.ee_position[:, 0]
        designed = designed_response(inertia)
        fit = fit_second_order(response.time, x, guess_frequency=designed["natural_frequency"])
        stiffness = FORCE / fit.steady_state
        fitted = {
            "natural_frequency": fit.natural_frequency,
            "damping_ratio": fit.damping_ratio,
            "static_deflection": fit.steady_state,
            "stiffness": stiffness,
            "inertia": stiffness / fit.natural_frequency**2,
        }
        label = f"M* = {inertia:g} kg, " + ("F/T feedback" if feedback == "ft_sensor" else f"feedback: {feedback}")
        return DemoRun(
            label=label,
            inertia=inertia,
            feedback=feedback,
            designed=designed,
            fitted=fitted,
            arm_inertia_x=float(1.0 / lambda_inv[0, 0]),
            off_axis_max=float(np.abs(response.ee_position[:, 1:]).max()),
            rms_residual=fit.rms_residual,
            clipped_steps=int(arm.clipped_steps),
            time=response.time,
            x=x,
        )
    finally:
        env.close()


def summary_table(runs: Sequence[DemoRun]) -> str:
    """Markdown table of designed and fitted values (fitted / designed in the ratio columns)."""
    lines = [
        "| run | wn design (rad/s) | wn fit | zeta design | zeta fit | x_ss design (mm) | x_ss fit (mm) "
        "| M_app (kg) | wn ratio | zeta ratio | x_ss ratio | M_app / M* | off-axis max (mm) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for run in runs:
        d, f, r = run.designed, run.fitted, run.ratios
        lines.append(
            f"| {run.label} | {d['natural_frequency']:.2f} | {f['natural_frequency']:.2f} "
            f"| {d['damping_ratio']:.3f} | {f['damping_ratio']:.3f} "
            f"| {1e3 * d['static_deflection']:.2f} | {1e3 * f['static_deflection']:.2f} "
            f"| {f['inertia']:.2f} | {r['natural_frequency']:.3f} | {r['damping_ratio']:.3f} "
            f"| {r['static_deflection']:.3f} | {r['inertia']:.3f} | {1e3 * run.off_axis_max:.2f} |"
        )
    return "\n".join(lines)


def plot_runs(runs: Sequence[DemoRun], path: Path) -> None:
    """One panel per run: measured x(t) beside the designed analytic response."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .response import second_order_step

    fig, axes = plt.subplots(1, len(runs), figsize=(4.6 * len(runs), 3.8), sharey=True, squeeze=False)
    for ax, run in zip(axes[0], runs, strict=True):
        d, f = run.designed, run.fitted
        t_fine = np.linspace(0.0, float(run.time[-1]), 1000)
        designed = second_order_step(t_fine, d["natural_frequency"], d["damping_ratio"], d["static_deflection"])
        ax.plot(t_fine, 1e3 * designed, "k--", lw=1.5, label="designed M*, B*, K*")
        ax.plot(
            run.time,
            1e3 * run.x,
            color="tab:red" if run.feedback == "none" else "tab:blue",
            lw=1.5,
            label="simulated Panda",
        )
        ax.axhline(1e3 * d["static_deflection"], color="0.7", lw=0.8, zorder=0)
        ax.set_title(run.label, fontsize=10)
        ax.set_xlabel("time after the push (s)")
        ax.text(
            0.97,
            0.3,
            f"wn {f['natural_frequency']:.2f} (design {d['natural_frequency']:.2f}) rad/s\n"
            f"zeta {f['damping_ratio']:.3f} (design {d['damping_ratio']:.2f})\n"
            f"x_ss {1e3 * f['static_deflection']:.2f} (design {1e3 * d['static_deflection']:.1f}) mm\n"
            f"apparent inertia {f['inertia']:.2f} kg",
            transform=ax.transAxes,
            ha="right",
            va="center",
            fontsize=8,
            bbox={"boxstyle": "round", "fc": "white", "ec": "0.8"},
        )
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("end-effector x displacement (mm)")
    axes[0][0].legend(loc="upper right", fontsize=8)
    peak = max(max(float(np.max(run.x)), 1.6 * run.designed["static_deflection"]) for run in runs)
    axes[0][0].set_ylim(top=1e3 * peak * 1.15)
    fig.suptitle(
        f"Panda, Cartesian impedance law, {FORCE:g} N step along x, K* = {STIFFNESS:g} N/m, zeta = {DAMPING_RATIO:g}"
        f" (arm's own inertia along x: {runs[0].arm_inertia_x:.1f} kg)",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run_demo(
    out_dir: str | os.PathLike = "runs/demo", seconds: float = 3.0, inertias: Sequence[float] = DEFAULT_INERTIAS
) -> list[DemoRun]:
    """Run every configuration, write the plot and the summaries to ``out_dir``, print the table."""
    if not inertias:
        raise ValueError("inertias must name at least one M*")
    if not (seconds > 0 and math.isfinite(seconds)):
        raise ValueError(f"seconds must be positive, got {seconds!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    configs = [(float(m), "ft_sensor") for m in inertias] + [(float(inertias[0]), "none")]
    runs = [run_step_response(m, feedback, seconds) for m, feedback in configs]

    plot_path = out / "step_response.png"
    plot_runs(runs, plot_path)
    table = summary_table(runs)
    meta = {
        "robot": "Panda",
        "task": "Lift (robosuite), initialization_noise=None",
        "space": "cartesian",
        "model": "mujoco",
        "force_N": [FORCE, 0.0, 0.0],
        "stiffness_N_per_m": STIFFNESS,
        "damping_ratio": DAMPING_RATIO,
        "seconds": seconds,
        "physics_dt_s": float(runs[0].time[1] - runs[0].time[0]) if len(runs[0].time) > 1 else None,
    }
    (out / "summary.json").write_text(json.dumps({**meta, "runs": [r.to_json() for r in runs]}, indent=2) + "\n")
    (out / "summary.md").write_text(
        "# Step-response demo\n\n"
        f"Panda (robosuite Lift), Cartesian law with the MuJoCo model, a {FORCE:g} N step along world x, "
        f"K* = {STIFFNESS:g} N/m, zeta = {DAMPING_RATIO:g}, {seconds:g} s per run. "
        f"The arm's own inertia against a pure x force is {runs[0].arm_inertia_x:.2f} kg in this pose. "
        "Fitted values come from a second-order fit of the measured x(t); M_app = F / (x_ss wn²). "
        "Ratios are fitted / designed. Off-axis max is the largest |y| or |z| excursion. "
        "A heavy M* sticks near its second turning point: the joints' dry friction is compensated by a "
        "smooth model that vanishes at rest.\n\n" + table + "\n\n![step response](step_response.png)\n"
    )
    print(table)
    print(f"\nwrote {plot_path}, {out / 'summary.json'}, {out / 'summary.md'}")
    return runs
