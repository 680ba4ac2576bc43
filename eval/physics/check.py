"""Measurements of the arm envs' physics through ``gym.make``: what ``docs/physics.md`` reports and the tests check.

``impedance-gym physics-check`` (:func:`print_report`) prints, for the arm envs (Panda):

* the steady deflection under a constant push against F/K*, and the ringing frequency and damping ratio
  fitted to the push's step response against the design (Reach-v0, fixed gains, ideal feedback);
* MuJoCo's fluid forces on the arm's joints after one random step with robosuite's air (density 1.2,
  viscosity 2e-5) and as built here (off), and the relative difference of ``tau_cmd`` between the
  ``mujoco`` and ``pinocchio`` model sources over the first steps of a seeded rollout, per env;
* the translational M* in force in contact at both ends of the inertia action (``variable_full``,
  scripted baseline, F/T feedback) on Wipe-v0 and PegInHole-v0.

Every function builds its envs with ``gym.make`` and its public keyword arguments.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ...envs.action_space import GAINS_MODES
from ...envs.task_card import task_cards
from .response import fit_second_order


def arm_ids() -> tuple[str, ...]:
    """The ids whose task card asks for the physics check (the robosuite-backed base tasks; UnitMass has no model
    source: its model is exact by construction)."""
    return tuple(card.id for card in task_cards() if card.physics_check)


ROBOSUITE_AIR = (1.2, 2e-5)
"""robosuite's world ``<option density viscosity>`` (kg/m³, Pa·s), which make_robosuite_env turns off."""


def _make(env_id: str, **kwargs: Any):
    import gymnasium as gym

    from ...envs import register_envs

    register_envs()
    return gym.make(env_id, **kwargs)


def push_response(
    stiffness: float,
    inertia: float,
    damping_ratio: float,
    force: float = 10.0,
    seconds: float = 4.0,
    axis: int = 0,
    **kwargs: Any,
) -> tuple[np.ndarray, np.ndarray]:
    """Reach-v0, fixed gains (K* ``stiffness`` N/m and M* ``inertia`` kg on x, y, z; rotation at the defaults),
    ideal feedback, zero actions, pushed from rest by ``force`` N along world ``axis`` at t = 0.

    Returns:
        time (T,) s at the end of each policy step, and the end effector's displacement along ``axis`` (T,) m.
    """
    gains = {"K": [stiffness] * 3 + [50.0] * 3, "damping_ratio": damping_ratio, "M": [inertia] * 3 + [0.1] * 3}
    env = _make(
        "impedance_gym/Reach-v0",
        gains="fixed",
        space="cartesian",
        ext_force_source="ideal",
        fixed_gains=gains,
        max_episode_steps=-1,
        **kwargs,
    )
    try:
        _, info = env.reset(seed=0)
        start = info["ee_pos"][axis]
        wrench = np.zeros(6)
        wrench[axis] = force
        env.unwrapped.set_external_wrench(wrench)
        steps = round(seconds * env.unwrapped.control_freq)
        zero = np.zeros(env.action_space.shape)
        x = np.empty(steps)
        for k in range(steps):
            _, _, terminated, _, info = env.step(zero)
            if terminated:
                raise RuntimeError(f"the push diverged at step {k} (K*={stiffness}, M*={inertia})")
            x[k] = info["ee_pos"][axis] - start
        return np.arange(1, steps + 1) / env.unwrapped.control_freq, x
    finally:
        env.close()


def steady_deflection_ratio(stiffness: float, force: float = 10.0, inertia: float = 4.0, seconds: float = 4.0) -> float:
    """The deflection over the last 0.5 s of a critically damped push, divided by F/K* (1 is the design)."""
    time, x = push_response(stiffness, inertia, 1.0, force, seconds)
    return float(x[time > time[-1] - 0.5].mean() / (force / stiffness))


def ringing(stiffness: float = 100.0, inertia: float = 8.0, damping_ratio: float = 0.05, seconds: float = 8.0):
    """Fitted (frequency / sqrt(K*/M*), damping ratio / design) of the push's step response."""
    designed = np.sqrt(stiffness / inertia)
    time, x = push_response(stiffness, inertia, damping_ratio, 10.0, seconds)
    fit = fit_second_order(time, x, designed)
    return fit.natural_frequency / designed, fit.damping_ratio / damping_ratio


def fluid_torque(env_id: str, air: tuple[float, float] | None = None, seed: int = 0) -> float:
    """Largest |qfrc_fluid| on the arm's joints (N·m) after one seeded random step, with ``air`` = (density,
    viscosity) put back into the model (None: the model as built, fluid off)."""
    env = _make(env_id)
    try:
        base = env.unwrapped
        if air is not None:
            base.model.opt.density, base.model.opt.viscosity = air
        env.reset(seed=seed)
        env.step(np.random.default_rng(seed).uniform(-1, 1, env.action_space.shape))
        return float(np.abs(base.data.qfrc_fluid[base.arm.dof_ids]).max())
    finally:
        env.close()


def model_source_difference(
    env_id: str, gains: str = "variable_kd", steps: int = 5, seed: int = 0, air: tuple[float, float] | None = None
) -> np.ndarray:
    """``|tau_mujoco - tau_pinocchio| / |tau_mujoco|`` at each of the first ``steps`` steps of the same seeded
    rollout (same random actions) in a ``mujoco`` and a ``pinocchio`` env, shape (steps,)."""
    taus = {}
    for model in ("mujoco", "pinocchio"):
        env = _make(env_id, model=model, gains=gains)
        try:
            if air is not None:
                env.unwrapped.model.opt.density, env.unwrapped.model.opt.viscosity = air
            env.reset(seed=seed)
            rng = np.random.default_rng(seed)
            taus[model] = np.array(
                [env.step(rng.uniform(-1, 1, env.action_space.shape))[4]["tau_cmd"] for _ in range(steps)]
            )
        finally:
            env.close()
    return np.linalg.norm(taus["mujoco"] - taus["pinocchio"], axis=1) / np.linalg.norm(taus["mujoco"], axis=1)


def _scripted(env) -> Callable[[np.ndarray], np.ndarray]:
    """The task's scripted baseline as ``obs -> action`` (float64; WipeSweep, PegAlignAndDescend)."""
    from ...policies.scripted import scripted_policy

    policy = scripted_policy(env)
    policy.reset()
    return policy.action


def contact_inertia(env_id: str, inertia_action: float, steps: int = 80, seed: int = 0) -> np.ndarray:
    """Translational M* in force (kg, (k, 3)) at the contact steps of the scripted baseline in ``variable_full``
    with F/T feedback, its K* and zeta slices holding the fixed gains and its inertia slice at
    ``inertia_action``. Contact: Wipe's ``in_contact``, PegInHole's step-mean contact force above 1 N."""
    env = _make(env_id, gains="variable_full", ext_force_source="ft_sensor")
    try:
        base = env.unwrapped
        layout = base.layout
        held = layout.encode(K=layout.fixed.K, damping_ratio=layout.fixed.damping_ratio)
        policy = _scripted(env)
        obs, _ = env.reset(seed=seed)
        if hasattr(policy, "reset"):
            policy.reset()
        inertia = []
        for _ in range(steps):
            action = np.asarray(policy(obs), dtype=np.float64).copy()
            for name in ("stiffness", "damping_ratio"):
                action[layout.slices[name]] = held[layout.slices[name]]
            action[layout.slices["inertia"]] = inertia_action
            obs, _, terminated, truncated, info = env.step(action)
            touching = info["in_contact"] if "in_contact" in info else info["contact_force"] > 1.0
            if touching:
                inertia.append(info["M"][:3].copy())
            if terminated or truncated:
                break
        return np.array(inertia).reshape(-1, 3)
    finally:
        env.close()


def print_report() -> None:
    """Print every measurement of the module docstring (a few minutes: it builds each arm env several times)."""
    print("Reach-v0, fixed gains, ideal feedback, 10 N push along x, zeta 1, M* 4 kg, 4 s:")
    for stiffness in (50.0, 150.0, 500.0, 2000.0):
        print(f"  K* = {stiffness:g} N/m: deflection / (F/K*) = {steady_deflection_ratio(stiffness):.4f}")
    for k, m, zeta in ((100.0, 8.0, 0.05), (100.0, 8.0, 0.1), (400.0, 2.0, 0.1)):
        frequency, damping = ringing(k, m, zeta)
        print(f"  K* = {k:g}, M* = {m:g}, zeta = {zeta:g}: frequency / design = {frequency:.4f}, "
              f"zeta / design = {damping:.4f}")  # fmt: skip
    print("\nmax |qfrc_fluid| on the arm after one random step (N·m), robosuite's air -> as built; "
          "tau_cmd mujoco vs pinocchio over 5 steps (relative, max), robosuite's air -> as built:")  # fmt: skip
    for env_id in arm_ids():
        before, after = fluid_torque(env_id, ROBOSUITE_AIR), fluid_torque(env_id)
        diff_before = model_source_difference(env_id, air=ROBOSUITE_AIR).max()
        diffs = {g: model_source_difference(env_id, g).max() for g in GAINS_MODES}
        cells = ", ".join(f"{g} {d:.2e}" for g, d in diffs.items())
        print(f"  {env_id}: fluid {before:.3g} -> {after:.3g}; tau difference {diff_before:.3g} -> {cells}")
    print("\nTranslational M* in force in contact (kg, median over contact steps and x, y, z), scripted baseline,")
    print("variable_full, F/T feedback, inertia action -1 and +1:")
    for env_id in ("impedance_gym/Wipe-v0", "impedance_gym/PegInHole-v0"):
        low, high = contact_inertia(env_id, -1.0), contact_inertia(env_id, 1.0)
        print(f"  {env_id}: {np.median(low, axis=0).round(1)} ({len(low)} steps) -> "
              f"{np.median(high, axis=0).round(1)} ({len(high)} steps), ratio "
              f"{(np.median(high, axis=0) / np.median(low, axis=0)).round(2)}")  # fmt: skip
