"""Energy bookkeeping of the energy tank on the arm envs, through ``gym.make`` (issue 26).

A rollout applies a push for some policy steps and a gain schedule, and records at every policy step:

* the impedance energy ``½ vᵀ M* v + ½ eᵀ K* e`` from the observation (``target_offset``, ``linear_velocity``,
  ``angular_velocity``) and ``info`` (``M``, ``K``), translational (the issue's quantity) and rotational;
* the tank's energy (``info["tank_energy"]``);
* the push's work on the arm, ``sum_k F · (p_{k+1} - p_k)`` over the physics steps (p the end-effector site, where
  the push acts; F is constant within a physics step, so this is the work up to the site path's curvature within
  2 ms). It is recorded by wrapping the arm's per-physics-step ``compute_torque``, which runs once per physics step.

Run as a script to print the issue's table (peak translational energy per 1 s window over 10 s), or with
``--paths`` the per-path accounting of :func:`energy_paths`::

    PYTHONPATH=<parent of the package> python tests/tank_energy.py [--paths]
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import gymnasium as gym
import numpy as np

import impedance_gym  # noqa: F401

SOFT, STIFF = 100.0, 1600.0  # N/m: the issue's pumping law
ISSUE_KWARGS = {
    "gains": "variable_k",
    "ext_force_source": "ideal",
    "fixed_gains": {"K": [500.0] * 3 + [50.0] * 3, "damping_ratio": 0.05},
    "max_episode_steps": 100000,
}


def pumping(soft: float = SOFT, stiff: float = STIFF) -> Callable[[np.ndarray, np.ndarray], float]:
    """The issue's law: translational K* ``soft`` while the arm moves away from the target (offset · v < 0),
    ``stiff`` while it returns."""
    return lambda offset, velocity: soft if float(offset @ velocity) < 0.0 else stiff


def constant(stiffness: float = 500.0) -> Callable[[np.ndarray, np.ndarray], float]:
    """Translational K* held at ``stiffness``."""
    return lambda offset, velocity: stiffness


@dataclasses.dataclass
class Rollout:
    """Per policy step (index 0 is the reset), shape (steps + 1,) each, J."""

    translational: np.ndarray  #: ½ vᵀ M* v + ½ eᵀ K* e, translational block
    rotational: np.ndarray  #: the same, rotational block
    tank: np.ndarray  #: the tank's energy (0 without a tank)
    work: np.ndarray  #: the push's work on the arm so far
    diverged: bool

    @property
    def impedance(self) -> np.ndarray:
        """Translational plus rotational impedance energy, J."""
        return self.translational + self.rotational

    def excess(self) -> np.ndarray:
        """``V + T - (V(0) + W + T(0))`` per policy step, J: positive where the bound is broken. A tank in debt
        (``T < 0``) counts as empty: its debt is energy the arm has and nothing paid for."""
        total = self.impedance + np.maximum(self.tank, 0.0)
        return total - (total[0] + self.work)

    def window_peaks(self, steps_per_window: int = 20) -> np.ndarray:
        """Peak translational energy in each window of ``steps_per_window`` policy steps (1 s at 20 Hz), J."""
        values = self.translational[1:]
        return values[: len(values) // steps_per_window * steps_per_window].reshape(-1, steps_per_window).max(1)


def _energy(obs_slices, obs: np.ndarray, info: dict, block: slice) -> float:
    offset = obs[obs_slices["target_offset"]].astype(np.float64)[block]
    name = "linear_velocity" if block.start == 0 else "angular_velocity"
    velocity = obs[obs_slices[name]].astype(np.float64)
    return 0.5 * float(velocity @ (info["M"][block] * velocity) + offset @ (info["K"][block] * offset))


def rollout(
    env_id: str = "impedance_gym/Reach-v0",
    schedule: Callable[[np.ndarray, np.ndarray], float] | Sequence[float] | None = None,
    *,
    steps: int = 200,
    push: Sequence[float] = (20.0, 0.0, 0.0),
    push_steps: int = 10,
    seed: int = 1,
    rotational_stiffness: float = 50.0,
    **kwargs,
) -> Rollout:
    """Run ``steps`` policy steps of ``env_id`` (``ISSUE_KWARGS`` updated by ``kwargs``) with a zero trajectory
    action, the translational K* from ``schedule`` (a function of the observed translational offset and velocity,
    or one value per step; default the issue's :func:`pumping`) and the force ``push`` (N, world frame) for the
    first ``push_steps`` steps."""
    schedule = pumping() if schedule is None else schedule
    env = gym.make(env_id, **{**ISSUE_KWARGS, **kwargs})
    try:
        return _run(env, schedule, steps, np.asarray(push, float), push_steps, seed, rotational_stiffness)
    finally:
        env.close()


def _run(env, schedule, steps, push, push_steps, seed, rotational_stiffness) -> Rollout:
    base = env.unwrapped
    arm, data, site = base.arm, base.data, base.arm.site_id
    slices = {name: base.observation_layout[name] for name in ("target_offset", "linear_velocity", "angular_velocity")}
    obs, info = env.reset(seed=seed)
    work = [0.0]
    last = {"position": data.site_xpos[site].copy(), "force": np.zeros(3)}
    compute_torque = arm.compute_torque

    def recording_compute_torque():
        position = data.site_xpos[site].copy()  # the state this physics step starts from (after mj_step1)
        work[0] += float(last["force"] @ (position - last["position"]))
        last["position"] = position
        last["force"] = np.zeros(3) if arm.external_wrench is None else arm.external_wrench[:3].copy()
        return compute_torque()

    arm.compute_torque = recording_compute_torque  # the step loop reads the attribute at every policy step
    trans, rot, tank, works = [], [], [], []

    def record(obs, info):
        trans.append(_energy(slices, obs, info, slice(0, 3)))
        rot.append(_energy(slices, obs, info, slice(3, 6)))
        tank.append(info.get("tank_energy", 0.0))
        works.append(work[0] + float(last["force"] @ (data.site_xpos[site] - last["position"])))

    record(obs, info)
    diverged = False
    for step in range(steps):
        base.set_external_wrench(np.r_[push, 0.0, 0.0, 0.0] if step < push_steps else None)
        offset = obs[slices["target_offset"]][:3].astype(np.float64)
        velocity = obs[slices["linear_velocity"]].astype(np.float64)
        k = schedule(offset, velocity) if callable(schedule) else float(schedule[step])
        action = base.layout.encode(K=[k] * 3 + [rotational_stiffness] * 3)
        obs, _, terminated, _, info = env.step(action)
        if terminated:
            diverged = bool(info["sim_unstable"])
            break
        record(obs, info)
    arrays = (np.array(a) for a in (trans, rot, tank, works))
    return Rollout(*arrays, diverged=diverged)


ISSUE_ROWS = (
    ("constant K* = 500 (control)", constant(), {}),
    ("pumping, default max_spring_wrench", pumping(), {}),
    ("pumping, max_spring_wrench=None", pumping(), {"max_spring_wrench": None}),
    ("pumping, zeta = 1", pumping(), {"fixed_gains": {"K": [500.0] * 3 + [50.0] * 3, "damping_ratio": 1.0}}),
)


def _summary(result: Rollout) -> str:
    peaks = result.window_peaks()
    after_push = float(result.translational[10])
    return (
        f"{peaks.min():8.3g} .. {peaks.max():8.3g} J (first {peaks[0]:.3g}, last {peaks[-1]:.3g}); "
        f"V(push end) {after_push:.3g} J, W {result.work[-1]:.3g} J, max excess {result.excess().max():.3g} J"
        + (" DIVERGED" if result.diverged else "")
    )


def main() -> None:
    import sys

    if "--paths" in sys.argv:
        for label, kwargs in (
            ("default max_spring_wrench", {}),
            ("max_spring_wrench=None", {"max_spring_wrench": None}),
        ):
            for passivity in ("none", "tank"):
                paths = energy_paths(passivity=passivity, **kwargs)
                print(f"{label:26s} {passivity:5s} " + " ".join(f"{k} {v:.3g}" for k, v in paths.items()), flush=True)
        return
    for label, schedule, kwargs in ISSUE_ROWS:
        for passivity in ("none", "tank"):
            result = rollout(schedule=schedule, passivity=passivity, **kwargs)
            print(f"{label:38s} {passivity:5s} {_summary(result)}", flush=True)


def energy_paths(steps: int = 200, **kwargs) -> dict[str, float]:
    """Where the impedance energy of a rollout (the issue's pumping schedule by default) came from, J over the run,
    accounted per physics step in error coordinates (V = ½ ėᵀ M* ė + ½ eᵀ K* e, 6-D, gains in force; diagnostic:
    reads the arm's internals). ``dV = gain jumps + port + clipping - damper + segment starts + rest``:

    * ``gain_jumps``: V's jumps where the gains in force change (what an ideal tank pays), ``>0`` parts summed;
    * ``port``: ``F^ᵀ de``, the fed-back wrench's work on the error;
    * ``clipping``: ``-ėᵀ M* J M⁻¹ (τ_applied - τ_cmd) dt``, the work of the torque saturation on the designed loop;
    * ``damper``: ``ėᵀ B* ė dt`` (trapezoid), the designed dissipation (what 737b34c's tank credited);
    * ``segment_starts``: what the rest is on the first physics step of each policy step (the trajectory's
      discontinuities: a new segment keeps only the angular velocity along its own axis);
    * ``rest``: the remainder (zero-order hold, one-step-old feedback, integrator), summed;
    * ``observed_gain``: the largest ``V - V_obs`` mismatch between the impedance energy in error coordinates and
      the issue's measure from the observation (v instead of ė: the target's own motion).
    """
    from impedance_gym.control import pose_error
    from impedance_gym.control.passivity import impedance_energy

    env = gym.make("impedance_gym/Reach-v0", **{**ISSUE_KWARGS, **kwargs})
    base = env.unwrapped
    arm = base.arm
    totals = dict.fromkeys(("gain_jumps", "refunds", "port", "clipping", "damper", "segment_starts", "rest"), 0.0)
    last: dict = {}
    compute_torque = arm.compute_torque

    def accounting():
        tau = compute_torque()
        q, qd = arm.data.qpos[arm.qpos_ids].copy(), arm.data.qvel[arm.dof_ids].copy()
        terms, kinematics = arm.dynamics.compute(q, qd)
        target, gains = arm.target, arm.gains
        error, rate = pose_error(target, kinematics), target.twist - kinematics.jacobian @ qd
        energy = impedance_energy(gains, error, rate)
        damper = float(rate @ gains.damping @ rate)
        if last:
            before = impedance_energy(last["gains"], error, rate)
            jump = energy - before
            totals["gain_jumps" if jump > 0 else "refunds"] += jump
            port = float(last["feedback"] @ (error - last["error"]))
            clipping = last["clipping"] * arm.dt
            dissipated = 0.5 * (damper + last["damper"]) * arm.dt
            rest = before - last["energy"] - port - clipping + dissipated
            totals["port"] += port
            totals["clipping"] += clipping
            totals["damper"] += dissipated
            totals["segment_starts" if arm.substep == 1 else "rest"] += rest
        dtau = arm.tau_applied - arm.tau_cmd
        last.update(
            gains=gains, error=error, energy=energy, damper=damper, feedback=arm.wrench_feedback.copy(),
            clipping=-float(rate @ gains.inertia @ kinematics.jacobian @ np.linalg.solve(terms.mass_matrix, dtau)),
        )  # fmt: skip
        return tau

    arm.compute_torque = accounting
    slices = {name: base.observation_layout[name] for name in ("target_offset", "linear_velocity", "angular_velocity")}
    obs, info = env.reset(seed=1)
    schedule, mismatch = pumping(), 0.0
    for step in range(steps):
        base.set_external_wrench(np.r_[20.0, 0.0, 0.0, 0.0, 0.0, 0.0] if step < 10 else None)
        offset = obs[slices["target_offset"]][:3].astype(np.float64)
        velocity = obs[slices["linear_velocity"]].astype(np.float64)
        obs, _, terminated, _, info = env.step(base.layout.encode(K=[schedule(offset, velocity)] * 3 + [50.0] * 3))
        if terminated:
            break
        observed = _energy(slices, obs, info, slice(0, 3)) + _energy(slices, obs, info, slice(3, 6))
        mismatch = max(mismatch, abs(last["energy"] - observed))
    env.close()
    return {**totals, "final_energy": last["energy"], "observed_mismatch": mismatch}


if __name__ == "__main__":
    main()
