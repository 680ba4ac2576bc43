"""``impedance_gym/UnitMass-v0`` as a numpy-batched Gymnasium ``VectorEnv``: N bodies stepped at once.

``gym.make_vec("impedance_gym/UnitMass-v0", num_envs=N, vectorization_mode="vector_entry_point", **kwargs)``
returns :class:`UnitMassVectorEnv`. It takes :class:`~impedance_gym.envs.unit_mass_v0.UnitMassEnv`'s keyword
arguments (validated by building one UnitMassEnv, whose action layout, Hermite basis and settings it shares),
plus ``max_episode_steps`` (by default the registration's: 60 for v0) and ``autoreset_mode``.

Body i is the single env, bit for bit: the same law, plant, rewards and per-episode randomisation, each body
with its own generator, seeded ``seed + i`` by ``reset(seed=seed)`` (Gymnasium's convention for vector envs;
a list of N seeds seeds each). ``tests/test_unit_mass_env.py`` checks observations and rewards of every body
against a single ``gym.make("impedance_gym/UnitMass-v0")`` seeded the same way.

The law is :func:`impedance_gym.control.joint_impedance_torque` written out for N independent bodies
(:func:`batched_joint_torque`: diagonal 1x1 gains and the unit-mass model, elementwise over the batch instead
of N x N matrices); the tests hold it to the reference law bit for bit.

Autoreset: ``AutoresetMode.NEXT_STEP`` (Gymnasium's default): the step after a body's episode ends resets it
(its action is ignored) and returns its first observation, reward 0 and neither flag. ``SAME_STEP`` resets in
the step that ended the episode and returns the last observation in ``info["final_obs"]`` (what
stable-baselines3's ``VecEnv`` convention needs). The time limit truncates (``truncated``, never
``terminated``) after ``max_episode_steps`` steps, as ``TimeLimit`` does for the single env.

Not supported (the single env has them): ``render_mode``, ``set_external_wrench``, ``record_substeps``.

Bad input: ``num_envs < 1`` raises ``ValueError``; actions of a shape other than ``(num_envs, action size)``
raise :class:`~impedance_gym.control.exceptions.ShapeError` and non-finite ones
:class:`~impedance_gym.control.exceptions.NonFiniteError` (both ``ValueError``), before anything changes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from ..control.exceptions import NonFiniteError, ShapeError
from . import registered_episode_steps
from .action_space import GAIN_KEYS
from .unit_mass_v0 import (
    DIVERGED_POSITION,
    DIVERGED_VELOCITY,
    VIRTUAL_RANGE,
    UnitMassEnv,
    force_kernel,
    segment_samples,
)

REWARD_TERMS = ("force", "progress", "over_limit", "action_rate", "diverged")
"""The reward's named terms, in the single env's order (their sum is the reward)."""


def batched_joint_torque(
    q: np.ndarray,
    qd: np.ndarray,
    position: np.ndarray,
    velocity: np.ndarray,
    acceleration: np.ndarray,
    stiffness: np.ndarray,
    damping: np.ndarray,
    inertia_inv: np.ndarray,
    tau_ext: np.ndarray,
) -> np.ndarray:
    """:func:`~impedance_gym.control.joint_impedance_torque` for N one-axis unit masses at once, shape (N,).

    The same arithmetic in the same order as the reference with 1x1 gains and the unit-mass model
    (``M^ = 1``, no bias or friction): ``qdd_cmd = qdd* - inv(M*) (B* (qd - qd*) + K* (q - q*) + tau_ext)``,
    ``tau = 1 qdd_cmd + 0 + 0 + tau_ext``. All inputs (N,): m, m/s, m/s², N/m, N·s/m, 1/kg, N.
    Non-finite values propagate (the caller checks the output, as the reference does).
    """
    restoring = damping * (qd - velocity) + stiffness * (q - position) + tau_ext
    qdd_cmd = acceleration - inertia_inv * restoring
    return 1.0 * qdd_cmd + 0.0 + 0.0 + tau_ext


class UnitMassVectorEnv(gym.vector.VectorEnv):
    """N UnitMass-v0 bodies in numpy arrays (see the module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}
    env_class: ClassVar[type[UnitMassEnv]] = UnitMassEnv
    """The single env each body is (a variant's vector env names its own)."""

    def __init__(
        self,
        num_envs: int,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if max_episode_steps is None:
            max_episode_steps = registered_episode_steps(self.env_class)
        if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int) or max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be an integer >= 1, got {max_episode_steps!r}")
        mode = AutoresetMode(autoreset_mode)
        if mode == AutoresetMode.DISABLED:
            raise ValueError("autoreset_mode must be next_step or same_step, got disabled")
        if kwargs.get("render_mode") is not None:
            raise ValueError(f"the vector env does not render, got render_mode={kwargs['render_mode']!r}")
        # validates the arguments; its layout and settings (the episode length included) are shared
        self.template = self.env_class(episode_steps=max_episode_steps, **kwargs)
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.render_mode = None
        self.single_action_space = self.template.action_space
        self.single_observation_space = self.template.observation_space
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._generators = [np.random.default_rng() for _ in range(self.num_envs)]
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._state: dict[str, np.ndarray] = {}
        self._reset_bodies(np.ones(self.num_envs, dtype=bool))

    # -- state ----------------------------------------------------------------------------------
    def _initial_row(self) -> dict[str, np.ndarray]:
        """One body's state at rest at q = 0 with the fixed gains (reset overwrites q, the surface and the forces)."""
        layout = self.template.layout
        fixed = layout.fixed
        values = {key: getattr(fixed, key)[None, :].copy() for key in GAIN_KEYS}
        gains = fixed.gains  # B* as the single env computes it
        row = {
            "q": np.zeros(1),
            "qd": np.zeros(1),
            "goal": np.zeros(1),
            "goal_velocity": np.zeros(1),
            "target_position": np.zeros(1),
            "K": np.array([gains.stiffness[0, 0]]),
            "B": np.array([gains.damping[0, 0]]),
            "M": np.array([gains.inertia[0, 0]]),
            "gain_obs": self._normalised_gains(values),
            "prev_action": layout.encode()[None, :],
            "surface": np.zeros(1),
            "estimate": np.zeros(1),
            "time": np.zeros(1),
            "hold": np.zeros(1),
            "held": np.zeros(1, dtype=bool),
            "failed": np.zeros(1, dtype=bool),
            "unstable": np.zeros(1, dtype=bool),
            "tau_cmd": np.zeros(1),
            "elapsed": np.zeros(1, dtype=np.int64),
            "force": np.zeros(1),
            "force_max": np.zeros(1),
            "reading": np.zeros(1),
        }
        row.update({f"value_{key}": values[key] for key in GAIN_KEYS})
        return row

    # -- hooks of a variant's vector env (UnitMass-v1); v0's are the still wall and no push -------------------
    def _draw_variant(self, rng: np.random.Generator) -> tuple[float, ...]:
        """A body's draws after v0's at reset, in the single env's order (v0: none)."""
        return ()

    def _reset_variant(self, index: np.ndarray, draws: np.ndarray) -> None:
        """Store the draws (count, n) of the bodies in ``index`` being reset."""

    def _wall(self, time: np.ndarray, surface: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """The wall's position (N,) and velocity ((N,) or None: still) at each body's ``time``."""
        return surface, None

    def _push(
        self, time: np.ndarray, force: np.ndarray, tracking_error: np.ndarray, live: np.ndarray
    ) -> np.ndarray | None:
        """The variant's force (N,) on the bodies at one physics step (None: none); ``live`` bodies count it."""
        return None

    def _variant_terms(
        self,
        terms: dict[str, np.ndarray],
        reward: np.ndarray,
        over_limit: np.ndarray,
        unstable: np.ndarray,
        remaining: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Add a variant's reward terms to ``terms`` (in place, after v0's, in the single env's order of summing).

        Returns:
            the reward with them, and the bodies (N,) whose step ends the episode by a task failure (None: v0).
        """
        return reward, None

    def _variant_infos(self) -> dict[str, np.ndarray]:
        return {}

    def _reset_bodies(self, mask: np.ndarray) -> None:
        """Draw new episodes for the bodies in ``mask`` (N,) from their generators, as UnitMassEnv.reset does."""
        env, s = self.template, self._state
        if not s:  # first call: every body at the initial row
            self._row = self._initial_row()
            self._state = s = {key: np.repeat(value, self.num_envs, axis=0) for key, value in self._row.items()}
        index = np.flatnonzero(mask)
        count = index.size
        q0, surface, error = np.empty(count), np.empty(count), np.empty(count)
        low, high = env.surface_range
        variant = []
        for j, i in enumerate(index):  # per body, in the single env's order of draws
            rng = self._generators[i]
            q0[j] = rng.uniform(-env.reset_noise_scale, env.reset_noise_scale)
            surface[j] = rng.uniform(low, high)
            error[j] = rng.normal()
            variant.append(self._draw_variant(rng))
        estimate = surface + env.surface_noise * error
        every = count == self.num_envs
        for key, value in self._row.items():
            if every:
                s[key] = np.repeat(value, count, axis=0)
            else:
                s[key][index] = value
        for key in ("q", "goal", "target_position"):
            s[key][index] = q0
        s["surface"][index] = surface
        s["estimate"][index] = estimate
        self._reset_variant(index, np.array(variant, dtype=np.float64).reshape(count, -1))
        wall, wall_velocity = self._wall(np.zeros(self.num_envs), s["surface"])
        velocity = None if wall_velocity is None else wall_velocity[index]
        force = self._wall_force(q0, np.zeros(count), wall[index], velocity)
        s["force"][index] = force
        s["force_max"][index] = force
        s["reading"][index] = self._read_force(force, index)
        self._needs_reset[index] = False

    def _wall_force(
        self, q: np.ndarray, qd: np.ndarray, surface: np.ndarray, surface_velocity: np.ndarray | None = None
    ) -> np.ndarray:
        env = self.template
        penetration = q - surface
        relative = qd if surface_velocity is None else qd - surface_velocity
        push = np.maximum(0.0, env.wall_stiffness * penetration + env.wall_damping * relative)
        return np.where(penetration <= 0.0, 0.0, push)

    def _read_force(self, force: np.ndarray, index: np.ndarray) -> np.ndarray:
        noise = self.template.force_noise
        if noise == 0.0:
            return force.copy()
        draws = np.array([float(self._generators[i].normal()) for i in index])
        return force + noise * draws

    def _normalised_gains(self, values: dict[str, np.ndarray]) -> np.ndarray:
        bounds = self.template.layout.bounds
        return np.concatenate([bounds.to_unit(key, values[key]) for key in GAIN_KEYS], axis=1)

    def _observations(self) -> np.ndarray:
        s, env = self._state, self.template
        columns = [s["q"], s["qd"], s["reading"], s["force_max"], s["goal"], s["goal_velocity"]]
        obs = np.column_stack([*columns, s["gain_obs"], s["time"] / env.time_horizon, s["estimate"]]).astype(np.float32)
        bad = ~np.isfinite(obs).all(axis=1)
        if bad.any():  # a corrupted state: a replay buffer must not get NaN (as the single env)
            obs[bad] = 0.0
        return obs

    def _infos(self, stepped: np.ndarray, terms: dict[str, np.ndarray] | None) -> dict[str, Any]:
        s = self._state
        info: dict[str, Any] = {
            "contact_force": s["force"].copy(),
            "contact_force_max": s["force_max"].copy(),
            "surface_position": s["surface"].copy(),
            "hold_time": s["hold"].copy(),
            "is_success": s["held"] & ~s["failed"],
            "sim_unstable": s["unstable"].copy(),
            "virtual_position": s["target_position"].copy(),
            **self._variant_infos(),
        }
        every = np.ones(self.num_envs, dtype=bool)
        for key in list(info):
            info[f"_{key}"] = every
        if terms is not None:
            for name, value in terms.items():
                info[f"reward/{name}"] = np.where(stepped, value, 0.0)
                info[f"_reward/{name}"] = stepped.copy()
        return info

    # -- Gymnasium API --------------------------------------------------------------------------
    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every body. ``seed``: None, an int (body i gets ``seed + i``) or a list of ``num_envs`` seeds."""
        if options:
            raise ValueError(f"the vector env takes no reset options, got {sorted(options)}")
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be None, an int or {self.num_envs} seeds, got {len(seeds)}")
        for i, value in enumerate(seeds):  # as gym.Env.reset: a seed re-seeds the body's generator, None keeps it
            if value is not None:
                self._generators[i], _ = gym.utils.seeding.np_random(int(value))
        self._reset_bodies(np.ones(self.num_envs, dtype=bool))
        return self._observations(), self._infos(np.zeros(self.num_envs, dtype=bool), None)

    def _check_actions(self, actions: object) -> np.ndarray:
        array = np.array(actions, dtype=np.float64)
        expected = (self.num_envs, self.template.layout.size)
        if array.shape != expected:
            raise ShapeError("actions", expected, array.shape)
        if not np.isfinite(array).all():
            raise NonFiniteError("actions")
        return np.clip(array, -1.0, 1.0)

    def _gain_values(self, unit: np.ndarray) -> dict[str, np.ndarray]:
        """Per-body gain values (N, 1) of each key, as ``ActionLayout.gain_values`` with the gains in force."""
        layout, s = self.template.layout, self._state
        slices = layout.slices
        names = {"K": "stiffness", "damping_ratio": "damping_ratio", "M": "inertia"}
        values = {}
        for key in GAIN_KEYS:
            if key in layout.variable_gains:
                values[key] = layout.bounds.from_unit(key, unit[:, slices[names[key]]])
            else:
                values[key] = s[f"value_{key}"]
        if layout.rate_limit is not None and layout.variable_gains:
            previous = {key: s[f"value_{key}"] for key in GAIN_KEYS}
            values = layout.rate_limit.apply(previous, values, layout.variable_gains, layout.bounds)
        return values

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every body; bodies whose episode ended last step are reset instead (``NEXT_STEP``)."""
        unit = self._check_actions(actions)  # raises before anything changes
        env, s = self.template, self._state
        resetting = self._needs_reset.copy()
        stepped = ~resetting

        values = self._gain_values(unit)
        k, zeta, m = (values[key][:, 0] for key in GAIN_KEYS)
        b = 2.0 * zeta * np.sqrt(k * m)  # ImpedanceGains.from_diagonal's B*
        m_inv = 1.0 / m  # np.linalg.inv of a 1x1 matrix is this, exactly

        start, start_velocity = s["goal"], s["goal_velocity"]
        goal = np.clip(start + unit[:, 0] * env.max_increment, *VIRTUAL_RANGE)
        goal_velocity = (goal - start) / env.control_period
        samples = segment_samples(env._weights, start, start_velocity, goal, goal_velocity)  # (n, 3, N)

        low, high = env.force_band
        half_width = 0.5 * (high - low) if high > low else 1.0
        hold_needed = env.hold_time - 1e-12
        dt, surface = env.dt, s["surface"]
        q, qd, tau = s["q"].copy(), s["qd"].copy(), s["tau_cmd"].copy()
        force, time, hold, held = s["force"].copy(), s["time"].copy(), s["hold"].copy(), s["held"].copy()
        target_position = s["target_position"].copy()
        kernel_sum, force_max = np.zeros(self.num_envs), np.zeros(self.num_envs)
        alive = np.ones(self.num_envs, dtype=bool)  # a body stops at its first unstable substep (the single env breaks)
        all_alive = True
        unstable = np.zeros(self.num_envs, dtype=bool)
        wall_k, wall_c = env.wall_stiffness, env.wall_damping
        for i in range(env.n_substeps):
            position, velocity, acceleration = samples[i]
            wall, wall_velocity = self._wall(time, surface)
            penetration = q - wall
            relative = qd if wall_velocity is None else qd - wall_velocity
            new_force = wall_k * penetration + wall_c * relative  # _wall_force, inlined (this loop is the env's cost)
            np.maximum(new_force, 0.0, out=new_force)
            np.copyto(new_force, 0.0, where=penetration <= 0.0)
            push = self._push(time, new_force, position - q, alive)
            exerted = new_force if push is None else new_force - push  # tau_ext, as the single env's
            new_tau = batched_joint_torque(q, qd, position, velocity, acceleration, k, b, m_inv, exerted)
            qdd = new_tau - exerted  # the plant: qdd + tau_ext = tau_cmd
            below = new_force < low
            outside = below | (new_force > high)
            distance = np.where(below, low - new_force, new_force - high) / half_width
            kernel = np.where(outside, force_kernel(distance), 1.0)
            qd_next = qd + qdd * dt
            q_next = q + qd_next * dt
            # One check for the common case: every body alive and sane (a non-finite torque makes q_next NaN).
            if all_alive and np.abs(q_next).max() <= DIVERGED_POSITION and np.abs(qd_next).max() <= DIVERGED_VELOCITY:
                target_position, force, tau = position, new_force, new_tau
                np.maximum(force_max, force, out=force_max)
                kernel_sum += kernel
                hold = np.where(outside, 0.0, hold + dt)
                held |= hold >= hold_needed
                time += dt
                q, qd = q_next, qd_next
                continue
            # Some body is (or just went) unstable: it stops where the single env breaks out of its loop.
            finite = np.isfinite(new_tau)
            target_position = np.where(alive, position, target_position)
            force = np.where(alive, new_force, force)
            unstable |= alive & ~finite  # the law rejected the state: no bookkeeping for this substep
            live = alive & finite
            tau = np.where(live, new_tau, tau)
            force_max = np.where(live, np.maximum(force_max, force), force_max)
            kernel_sum = np.where(live, kernel_sum + kernel, kernel_sum)
            hold = np.where(live, np.where(outside, 0.0, hold + dt), hold)
            held = np.where(live, held | (hold >= hold_needed), held)
            time = np.where(live, time + dt, time)
            sane = (np.abs(q_next) <= DIVERGED_POSITION) & (np.abs(qd_next) <= DIVERGED_VELOCITY)  # also NaN
            unstable |= live & ~sane
            alive = live & sane
            all_alive = False
            q, qd = np.where(alive, q_next, q), np.where(alive, qd_next, qd)

        # Commit the step (the resetting bodies are overwritten below).
        end_force = self._wall_force(q, qd, *self._wall(time, surface))
        force = np.where(unstable, force, end_force)
        force_max = np.where(unstable, force_max, np.maximum(force_max, end_force))
        over_limit = unstable | (force_max > env.force_limit)
        for key in GAIN_KEYS:
            s[f"value_{key}"] = values[key]
        s["gain_obs"] = self._normalised_gains(values)
        s["K"], s["B"], s["M"] = k, b, m
        s["q"], s["qd"], s["goal"], s["goal_velocity"] = q, qd, goal, goal_velocity
        s["target_position"] = target_position
        s["tau_cmd"] = np.where(np.isfinite(tau), tau, 0.0)
        s["time"], s["hold"], s["held"], s["unstable"] = time, hold, held, unstable
        s["force"], s["force_max"] = force, force_max
        s["failed"] = s["failed"] | over_limit
        s["reading"] = force.copy()
        if env.force_noise:  # draws only for the bodies that stepped, as the single env's generator would
            s["reading"][stepped] = self._read_force(force[stepped], np.flatnonzero(stepped))
        gap = np.maximum(0.0, surface - q)
        raw = {
            "force": kernel_sum / env.n_substeps,
            "progress": -np.minimum(1.0, gap / surface),
            "over_limit": np.where(over_limit, -1.0, 0.0),
            "action_rate": -np.mean((unit - s["prev_action"]) ** 2, axis=1),
        }
        s["prev_action"] = unit
        terms = {name: env.reward_weights[name] * raw[name] for name in REWARD_TERMS[:-1]}
        stable_sum = 0.0 + terms["force"] + terms["progress"] + terms["over_limit"] + terms["action_rate"]
        # a diverged step pays the worst stable rate for itself and each step it cuts off (as the single env)
        remaining = np.maximum(1, env.episode_steps - s["elapsed"])
        terms["diverged"] = np.where(unstable, env.worst_step_reward() * remaining - stable_sum, 0.0)
        reward = stable_sum + terms["diverged"]
        terminated = unstable | (over_limit & env.terminate_on_force_limit)
        reward, failed = self._variant_terms(terms, reward, over_limit, unstable, remaining)
        if failed is not None:
            terminated |= failed
        s["elapsed"] = s["elapsed"] + 1
        truncated = s["elapsed"] >= self.max_episode_steps

        reward = np.where(stepped, reward, 0.0)
        terminated &= stepped
        truncated &= stepped
        done = terminated | truncated
        mode = self.metadata["autoreset_mode"]
        if mode == AutoresetMode.NEXT_STEP:
            if resetting.any():
                self._reset_bodies(resetting)
            info = self._infos(stepped, terms)
            self._needs_reset = done
            return self._observations(), reward, terminated, truncated, info
        # SAME_STEP: the ended bodies are reset now; their last observation and info go to info["final_obs"]
        # and info["final_info"], and the top-level info describes the new episode (as SyncVectorEnv does).
        obs, info = self._observations(), self._infos(stepped, terms)
        if done.any():
            final_obs = np.empty(self.num_envs, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = obs[i].copy()
            final_info = info
            self._reset_bodies(done)
            obs = self._observations()
            info = self._infos(~done, terms)
            info["final_obs"], info["_final_obs"] = final_obs, done.copy()
            info["final_info"], info["_final_info"] = final_info, done.copy()
        return obs, reward, terminated, truncated, info

    def close_extras(self, **kwargs: Any) -> None:
        self.template.close()
