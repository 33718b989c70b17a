"""dm_control ports: DeepMind's control suite, a second MuJoCo implementation of the two robots.

- ``dmc/double_pendulum``: the suite's cartpole with two poles, *balanced*: dm_control's own
  ``cartpole.Balance(swing_up=False, sparse=False)`` task on the two-pole model, so the poles start
  near upright, as in the PyBullet and gymnasium double pendulums. The suite's registered
  ``cartpole`` / ``two_poles`` is not that task: despite its docstring ("the Cartpole Balance task
  with two poles") it builds ``Balance(swing_up=True)``, the lower pole hanging down. capbench
  assembles the balance variant from the suite's parts (:data:`CAPBENCH_TASKS`); domain revision 2
  (revision 1 was ``two_poles``, the swing-up, docs/fidelity.md).
- ``dmc/ant``: ``quadruped`` / ``walk``, the suite's four-legged walker asked to move forward at
  0.5 m/s (the Ant tasks reward forward progress; ``run`` asks for 5 m/s).

Each is ``dm_control.suite.load`` behind a small gymnasium adapter (:class:`DmControlEnv`;
shimmy's serves too but costs more per step), the observation dictionary flattened with its
keys sorted, exactly as shimmy and gymnasium's ``FlattenObservation`` give it. The episode
length and control step are the suite's: 1000 steps of 0.01 s (cartpole) and of 0.02 s
(quadruped, 4 physics steps each); dm_control never terminates these tasks early, so every
episode is truncated at 1000 steps.

Parameters are factors of the dm_control model's nominal values, written into
``physics.model`` before the reset and settled with ``mj_setConst`` (as the gymnasium MuJoCo
ports do). Mass scales a body's mass *and* its rotational inertia by the same factor: a heavier
body of the same shape, which is what PyBullet's ``changeDynamics(mass=...)`` does (it
recomputes the inertia from the collision shape). The quadruped's actuators are position servos
(``kp = 1000``: gain ``kp`` and bias ``-kp * q``), so its force scales ``kp`` in both places:
the torque at a given position error scales by the factor, while a scaled ``gear`` would also
move the servo's set-points. The cartpole's actuator is a motor, so its force scales the gear.
"""

from __future__ import annotations

import os
import sys
from typing import Any

import gymnasium as gym
import numpy as np

from domains.domain import Domain
from domains.mujoco_tasks import FRICTION, GRAVITY, _read_gear, _settle, _write_gear, mass_parameter
from domains.parameters import Parameter
from domains.registry import Requirement, register
from domains.splits import ant_splits, band_splits


def _dm_control_missing() -> str:
    if sys.version_info >= (3, 13):
        return (
            f"dm-control {DM_CONTROL_VERSION} does not install on Python {sys.version_info[0]}.{sys.version_info[1]} "
            "(its dependency labmaze has no wheel there and its source build needs Bazel), so capbench leaves it out; "
            "run the dmc/* domains under Python 3.11 or 3.12"
        )
    return f"install it with `pip install dm-control=={DM_CONTROL_VERSION}` (capbench's dependencies include it here)"


DM_CONTROL_VERSION = "1.0.52"
DM_CONTROL = Requirement("dm_control", _dm_control_missing)


def _import_suite() -> Any:
    """dm_control's suite. capbench renders nothing: without a display (and unless MUJOCO_GL says
    otherwise) dm_control is told to load no OpenGL backend, instead of trying GLFW and warning."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        os.environ.setdefault("MUJOCO_GL", "disable")
    from dm_control import suite

    return suite


def _two_poles_balance(random: Any = None) -> Any:
    """dm_control's cartpole balance task on the suite's two-pole model: ``cartpole.balance`` with the
    model of ``cartpole.two_poles`` (10 s at the model's 0.01 s step, the suite's default limit)."""
    _import_suite()
    from dm_control.rl import control
    from dm_control.suite import cartpole

    physics = cartpole.Physics.from_xml_string(*cartpole.get_model_and_assets(num_poles=2))
    task = cartpole.Balance(swing_up=False, sparse=False, random=random)
    return control.Environment(physics, task, time_limit=cartpole._DEFAULT_TIME_LIMIT)


# tasks capbench assembles from the suite's parts, where the suite registers none that is the task wanted
CAPBENCH_TASKS = {("cartpole", "two_poles_balance"): _two_poles_balance}


def load_task(domain: str, task: str) -> Any:
    """The dm_control environment of ``(domain, task)``: one of :data:`CAPBENCH_TASKS`, else the suite's own."""
    own = CAPBENCH_TASKS.get((domain, task))
    return own() if own is not None else _import_suite().load(domain, task)


class DmControlEnv(gym.Env):
    """A dm_control task as a gymnasium env with a flat observation.

    A small adapter of capbench's own: shimmy's ``DmControlCompatibilityV0`` plus gymnasium's
    ``FlattenObservation`` cost more of the quadruped's step time (``benchmarks/env_speed.py``).
    It does what they do, and gives the same vectors (tested): the observation dictionary
    flattened with its keys sorted (float64), the reward as a float, ``truncated`` at the task's
    time limit (a last step with discount > 0) and ``terminated`` on a last step with discount 0;
    ``reset(seed=...)`` reseeds the task's own random state. ``model`` and ``data`` are the
    task's ``mujoco.MjModel`` / ``MjData``, as on gymnasium's MuJoCo envs, so the same parameter
    code and trace scenes serve both MuJoCo families.
    """

    metadata = {"render_modes": []}  # noqa: RUF012 - gymnasium's class attribute

    def __init__(self, domain: str, task: str) -> None:
        self.suite_task = (domain, task)
        self.dm_env = load_task(domain, task)
        observation = self.dm_env.observation_spec()
        self._keys = tuple(sorted(observation))  # as shimmy + FlattenObservation order them
        size = sum(int(np.prod(spec.shape)) for spec in observation.values())
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,), np.float64)
        spec = self.dm_env.action_spec()
        self.action_space = gym.spaces.Box(
            np.broadcast_to(spec.minimum, spec.shape).astype(np.float64),
            np.broadcast_to(spec.maximum, spec.shape).astype(np.float64),
            spec.shape,
            np.float64,
        )
        self.control_timestep = float(self.dm_env.control_timestep())

    @property
    def physics(self) -> Any:
        return self.dm_env.physics

    @property
    def model(self) -> Any:
        return self.dm_env.physics.model.ptr

    @property
    def data(self) -> Any:
        return self.dm_env.physics.data.ptr

    def _flat(self, observation: Any) -> np.ndarray:
        return np.concatenate([np.ravel(observation[k]) for k in self._keys]).astype(np.float64, copy=False)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if seed is not None:
            self.dm_env.task._random = np.random.RandomState(seed)
        return self._flat(self.dm_env.reset().observation), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        timestep = self.dm_env.step(action)
        last = timestep.last()
        ended = last and timestep.discount == 0
        return self._flat(timestep.observation), float(timestep.reward or 0.0), ended, last and not ended, {}

    def close(self) -> None:
        self.dm_env.close()


def _raw_id(domain: str, task: str) -> str:
    return f"capbench/dmc-raw-{domain}-{task.replace('_', '-')}-v0"


def _register_raw(domain: str, task: str) -> str:
    """The adapter itself under a gymnasium id (what the domain wraps, for comparisons and tests)."""
    raw_id = _raw_id(domain, task)
    if raw_id not in gym.registry:
        gym.register(raw_id, entry_point=DmControlEnv, kwargs={"domain": domain, "task": task})
    return raw_id


def _builder(domain: str, task: str) -> Any:
    raw_id = _register_raw(domain, task)

    def build(seed: int | None = None, **kwargs: Any) -> gym.Env:
        return gym.make(raw_id, **kwargs)

    return build


def _read_servo_gain(u: Any) -> np.ndarray:
    """``kp`` of every position servo; NaN where the gain and the bias disagree (a half-applied write)."""
    gain, bias = u.model.actuator_gainprm[:, 0], -u.model.actuator_biasprm[:, 1]
    return np.where(np.isclose(gain, bias, rtol=1e-12, atol=0.0), gain, np.nan)


def _write_servo_gain(u: Any, values: np.ndarray) -> None:
    u.model.actuator_gainprm[:, 0] = values
    u.model.actuator_biasprm[:, 1] = -values


@register("dmc/double_pendulum", requires=DM_CONTROL)
def double_pendulum() -> Domain:
    return Domain(
        id="dmc/double_pendulum",
        description="dm_control cartpole with two poles, balanced from near upright (8-d observation, 1 motor)",
        engine="dm_control",
        raw_id=_raw_id("cartpole", "two_poles_balance"),
        build=_builder("cartpole", "two_poles_balance"),
        parameters=(
            mass_parameter("pole1_mass", "pole_1", "mass and inertia of the lower pole"),
            mass_parameter("pole2_mass", "pole_2", "mass and inertia of the upper pole"),
            Parameter(
                "force", "the cart motor's strength (its gear)", "model.actuator_gear[:, 0]", _read_gear, _write_gear
            ),
            GRAVITY,
        ),
        splits=band_splits(("pole1_mass", "pole2_mass", "force", "gravity")),
        apply_after_reset=False,
        settle=_settle,
        notes="1000 steps of 0.01 s; reward in [0, 1] per step (upright, centred, small control and velocity)",
        revision=2,  # revision 1 was the suite's two_poles, a swing-up task (module docstring)
    )


@register("dmc/ant", requires=DM_CONTROL)
def ant() -> Domain:
    return Domain(
        id="dmc/ant",
        description="dm_control quadruped, walk (forward at 0.5 m/s; 78-d observation, 12 position servos)",
        engine="dm_control",
        raw_id=_raw_id("quadruped", "walk"),
        build=_builder("quadruped", "walk"),
        parameters=(
            FRICTION,
            mass_parameter("torso_mass", "torso", "mass and inertia of the torso"),
            Parameter(
                "force",
                "servo strength: kp of every position actuator (gain and bias together)",
                "model.actuator_gainprm[:, 0], -model.actuator_biasprm[:, 1]",
                _read_servo_gain,
                _write_servo_gain,
            ),
            GRAVITY,
        ),
        splits=ant_splits(),
        apply_after_reset=False,
        settle=_settle,
        notes="1000 steps of 0.02 s; reward in [0, 1] per step (upright x forward speed towards 0.5 m/s)",
    )
