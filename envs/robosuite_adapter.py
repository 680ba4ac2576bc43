"""Thin adapter that puts :class:`~impedance_gym.envs.impedance_arm.ImpedanceArm` into robosuite.

robosuite's part-controller factory is a fixed if-chain, so the law enters
through its supported hook, the composite-controller registry: the composite
``IMPEDANCE_GYM`` builds :class:`ImpedancePartController` for each arm and
delegates every other part (grippers) to robosuite's own factory. The part
controller takes no action dimensions of its own: the environment sends the
virtual-trajectory goal and the gains straight to the bound ``ImpedanceArm``.

robosuite rebuilds its controllers at every reset, while the ``ImpedanceArm``
(with its pinocchio model and sensor state) lives as long as the environment;
:func:`bind_arm` attaches it to the fresh part controller after each reset.
"""

from __future__ import annotations

import ctypes.util
import logging
import os
from typing import Any

import mujoco
import numpy as np

# Offscreen rendering without a GPU: OSMesa (Debian's libosmesa6, `make system-deps`). Only chosen when the
# library exists: MUJOCO_GL=osmesa without it makes `import robosuite` fail even when nothing renders.
if "MUJOCO_GL" not in os.environ and ctypes.util.find_library("OSMesa"):
    os.environ["MUJOCO_GL"] = "osmesa"
logging.getLogger("robosuite_logs").setLevel(logging.ERROR)

import robosuite  # noqa: E402
from robosuite.controllers import load_composite_controller_config  # noqa: E402
from robosuite.controllers.composite.composite_controller import (  # noqa: E402
    CompositeController,
    register_composite_controller,
)
from robosuite.controllers.parts.controller import Controller  # noqa: E402
from robosuite.controllers.parts.controller_factory import controller_factory  # noqa: E402
from robosuite.controllers.parts.gripper.simple_grip import SimpleGripController  # noqa: E402
from robosuite.environments.robot_env import RobotEnv  # noqa: E402

from .impedance_arm import ArmBinding, ArmControlConfig, ImpedanceArm  # noqa: E402

COMPOSITE_NAME = "IMPEDANCE_GYM"
ARM_CONTROLLER_TYPE = "IMPEDANCE_GYM_ARM"


class ImpedancePartController(Controller):
    """robosuite part controller whose torques come from a bound :class:`ImpedanceArm`.

    Before :func:`bind_arm` it holds the arm still with gravity compensation.
    """

    def __init__(self, sim, joint_indexes, actuator_range, ref_name=None, part_name=None, naming_prefix=None,
                 lite_physics=True, **_robosuite_params: Any) -> None:  # fmt: skip
        super().__init__(sim, joint_indexes, actuator_range, ref_name, part_name, naming_prefix, lite_physics)
        self.control_dim = 0
        self.input_min, self.input_max = np.zeros(0), np.zeros(0)
        self.arm: ImpedanceArm | None = None
        self.torques = np.zeros(self.joint_dim)

    def set_goal(self, action: np.ndarray) -> None:
        """Called by robosuite at each policy step with this part's (empty) action slice."""

    def reset_goal(self) -> None:
        """Goals are reset by :meth:`ImpedanceArm.reset`."""

    def run_controller(self) -> np.ndarray:
        """One physics step of the law (robosuite then clips to ctrlrange again, a no-op)."""
        if self.arm is None:
            self.torques = np.array(self.sim.data.qfrc_bias[self.qvel_index])
        else:
            self.torques = self.arm.compute_torque()
        return self.torques

    @property
    def name(self) -> str:
        return ARM_CONTROLLER_TYPE


@register_composite_controller
class ImpedanceCompositeController(CompositeController):
    """Composite controller ``IMPEDANCE_GYM``: the seed's law on the arms, robosuite's own controllers elsewhere."""

    name = COMPOSITE_NAME

    def _init_controllers(self) -> None:
        for part_name, params in self.part_controller_config.items():
            if params["type"] == ARM_CONTROLLER_TYPE:
                self.part_controllers[part_name] = ImpedancePartController(**params)
            else:
                self.part_controllers[part_name] = controller_factory(
                    part_name=part_name, controller_type=params["type"], controller_params=params
                )

    def update_state(self) -> None:
        """Skip robosuite's per-substep base-pose lookups: the law works in the world frame."""

    @property
    def action_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """robosuite's limits, computed once: robosuite asks for them several times per physics step."""
        if getattr(self, "_action_limits", None) is None:
            self._action_limits = CompositeController.action_limits.fget(self)
        return self._action_limits

    def setup_action_split_idx(self) -> None:
        self._action_limits = None
        super().setup_action_split_idx()


def impedance_controller_config(robot: str) -> dict:
    """robosuite ``controller_configs`` that put the law on every arm of ``robot``."""
    config = load_composite_controller_config(robot=robot)
    config["type"] = COMPOSITE_NAME
    for part in config["body_parts"].values():
        if part.get("type", "").startswith(("OSC", "IK", "JOINT")):
            gripper = part.get("gripper", {"type": "GRIP"})
            part.clear()
            part.update({"type": ARM_CONTROLLER_TYPE, "gripper": gripper})
    return config


def arm_binding(env: Any, arm: str = "right") -> ArmBinding:
    """MuJoCo ids of ``env.robots[0]``'s ``arm``: joints, torque actuators, end-effector site, F/T sensor."""
    robot = env.robots[0]
    model = env.sim.model._model
    gripper = robot.gripper[arm]

    def sensor_id(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, gripper.important_sensors[name])

    return ArmBinding(
        joint_ids=tuple(int(j) for j in robot._ref_joints_indexes_dict[arm]),
        actuator_ids=tuple(int(a) for a in robot._ref_actuators_indexes_dict[arm]),
        site_id=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, gripper.important_sites["grip_site"]),
        force_sensor_id=sensor_id("force_ee"),
        torque_sensor_id=sensor_id("torque_ee"),
    )


def bind_arm(env: Any, arm_controller: ImpedanceArm, arm: str = "right") -> None:
    """Attach ``arm_controller`` to the part controller robosuite built at its last reset."""
    part = env.robots[0].composite_controller.part_controllers[arm]
    if not isinstance(part, ImpedancePartController):
        raise TypeError(
            f"the {arm!r} arm is not driven by {ARM_CONTROLLER_TYPE}; build the env with impedance_controller_config"
        )
    part.arm = arm_controller


def lite_substeps_supported(env: Any, arm: ImpedanceArm) -> bool:
    """Whether :func:`policy_step` may run the physics steps after a policy step's first one itself.

    That holds when robosuite's per-physics-step work there reduces to the law: one robot, every part
    enabled, one arm, driven by :class:`ImpedancePartController` bound to ``arm``, every other part a
    ``SimpleGripController`` without interpolator (its command is constant within a policy step), the
    task's ``_pre_action`` robosuite's own (a task that does per-physics-step work there keeps robosuite's
    loop) or robosuite's followed by the scene's ``physics_step_callback`` (:func:`runs_physics_step_callback`),
    every observable disabled, lite physics, no viewer. Check it again after each reset: robosuite rebuilds its
    controllers.
    """
    if len(env.robots) != 1 or not env.lite_physics or env.viewer is not None:
        return False
    if any(observable.is_enabled() for observable in env._observables.values()):
        return False
    if type(env)._pre_action is not RobotEnv._pre_action and not runs_physics_step_callback(env):
        return False
    robot = env.robots[0]
    parts = robot.composite_controller.part_controllers
    if not all(robot._enabled_parts.get(name, False) for name in parts):
        return False
    arms = [part for part in parts.values() if isinstance(part, ImpedancePartController)]
    others = [part for part in parts.values() if not isinstance(part, ImpedancePartController)]
    return (
        len(arms) == 1
        and arms[0].arm is arm
        and all(type(part) is SimpleGripController and part.interpolator is None for part in others)
    )


def runs_physics_step_callback(env: Any) -> bool:
    """Whether ``env``'s ``_pre_action`` is robosuite's followed by ``env.physics_step_callback()`` (when set), and
    nothing else: the class that defines it says so with ``callback_pre_action = _pre_action`` (the same function;
    a subclass's or a patched ``_pre_action`` is not it), over robosuite's own (e.g.
    :class:`~impedance_gym.envs.scenes.feeder.ImpedanceFeederScene`). The lite loop of :func:`policy_step` then
    calls the callback itself at the same point of each physics step."""
    owner = next(cls for cls in type(env).__mro__ if "_pre_action" in cls.__dict__)
    if owner.__dict__.get("callback_pre_action") is not owner.__dict__["_pre_action"]:
        return False
    return getattr(super(owner, env)._pre_action, "__func__", None) is RobotEnv._pre_action


def policy_step(env: Any, action: np.ndarray, lite_arm: ImpedanceArm | None = None) -> None:
    """One policy step of robosuite's simulation, as ``env.step(action)`` runs it, less its per-substep overhead.

    robosuite's ``step`` runs, at every physics step, ``mj_step1``, its ``_pre_action`` (each part
    controller, its output clipped to ctrlrange and written to ``ctrl``), ``mj_step2`` and the
    observables' update; then ``_post_action`` (reward bookkeeping, e.g. Wipe's markers) and its
    observation dict. With ``lite_arm`` (the bound arm, only if :func:`lite_substeps_supported`):

    * the first physics step runs what ``_pre_action`` runs there (the composite controller's ``set_goal``
      and ``run_controller``, each part's output clipped to its ctrlrange and written to ``ctrl``) except
      robosuite's per-policy-step proprioception buffers (``recent_qpos``, ``recent_ee_forcetorques``,
      ``recent_ee_acc``, ...): only robosuite's own observables and dense rewards read them, and nothing
      here uses either (the observables are disabled, the tasks compute their own rewards); they cost
      about a tenth of a policy step (``np.convolve`` per axis for ``recent_ee_acc``);
    * the others run the law directly and write only the arm's ``ctrl`` (the gripper's command is
      the one already written);
    * a scene's ``physics_step_callback`` (:func:`runs_physics_step_callback`) runs at every physics step after
      the torques are written, before ``mj_step2``, where its ``_pre_action`` runs it;
    * the observables' update (all disabled) and the observation dict (unused: the environments read
      the simulation directly) are skipped; ``_post_action``, ``timestep`` and ``cur_time`` are kept.

    The simulation evolves exactly as under ``env.step``.

    Raises:
        ValueError: the episode is done (as robosuite's ``step``).
    """
    if lite_arm is None:
        env.step(action)
        return
    if env.done:
        raise ValueError("executing action in terminated episode")
    env.timestep += 1
    model, data = env.sim.model._model, env.sim.data._data
    substeps = int(env.control_timestep / env.model_timestep)  # robosuite's count
    if len(action) != env.action_dim:  # robosuite's _pre_action asserts it
        raise ValueError(f"environment got invalid action dimension -- expected {env.action_dim}, got {len(action)}")
    robot = env.robots[0]
    composite, ctrl, ctrlrange = robot.composite_controller, data.ctrl, model.actuator_ctrlrange
    mujoco.mj_step1(model, data)
    # robosuite's FixedBaseRobot.control(action, policy_step=True), less the proprioception buffers.
    composite.set_goal(action)
    for part_name, applied in composite.run_controller(robot._enabled_parts).items():
        index = robot._ref_actuators_indexes_dict[part_name]
        ctrl[index] = np.clip(applied, ctrlrange[index, 0], ctrlrange[index, 1])
    callback = getattr(env, "physics_step_callback", None) if runs_physics_step_callback(env) else None
    if callback is not None:
        callback()
    mujoco.mj_step2(model, data)
    lite_arm.run_physics_steps(substeps - 1, callback)  # mj_step1, the law into the arm's ctrl, (callback,) mj_step2
    env.cur_time += env.control_timestep
    env._post_action(action)


def disable_fluid(env: Any) -> None:
    """Turn off MuJoCo's fluid forces in ``env``'s compiled model: ``opt.density = opt.viscosity = 0``.

    robosuite's worlds set air (density 1.2 kg/m³, viscosity 2e-5 Pa·s), and MuJoCo's inertia-box fluid
    model then drags each body with the box its mass and inertia imply: the Panda's 0.01 kg fingertip
    bodies get boxes of 2.45 m, the hand one of 1.5 m. On Reach-v0 after one random step that is up to
    22 N·m of ``qfrc_fluid`` on one joint (gravity torques are about 25 N·m), a drag no real arm has.
    The exact (``mujoco``) model cancelled it through ``qfrc_passive``, the ``pinocchio`` model could not,
    so the two differed by 3 to 8 % of ``tau_cmd`` (``docs/physics.md``). The scenes here have no
    object whose physics needs air, so fluid is off in every scene this package builds.
    """
    model = env.sim.model._model
    model.opt.density = 0.0
    model.opt.viscosity = 0.0


def make_robosuite_env(task: str, robot: str = "Panda", control_freq: float = 20.0, **kwargs: Any) -> Any:
    """A robosuite env whose arm controller is the impedance law (no cameras, no soft-reset rebuilds, no
    fluid forces: :func:`disable_fluid`).

    Args:
        task: a robosuite environment name ("Lift", "Door", "Wipe", ...) or a registered custom one.
        robot: robosuite robot name.
        control_freq: policy rate, Hz.
        kwargs: passed to ``robosuite.make``.
    """
    options = {
        "has_renderer": False,
        "has_offscreen_renderer": False,
        "use_camera_obs": False,
        "hard_reset": False,
        "ignore_done": True,
        "reward_shaping": True,
        **kwargs,
    }
    env = robosuite.make(
        task,
        robots=robot,
        controller_configs=impedance_controller_config(robot),
        control_freq=control_freq,
        **options,
    )
    disable_fluid(env)  # hard_reset=False: robosuite keeps this compiled model across resets
    return env


def make_impedance_arm(env: Any, config: ArmControlConfig, rng: np.random.Generator | None = None) -> ImpedanceArm:
    """Build the :class:`ImpedanceArm` for ``env``'s first robot and bind it."""
    arm = ImpedanceArm(env.sim.model._model, env.sim.data._data, arm_binding(env), config, 1.0 / env.control_freq, rng)
    bind_arm(env, arm)
    return arm
