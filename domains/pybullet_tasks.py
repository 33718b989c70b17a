"""PyBullet Ant and inverted double pendulum, on ``pybullet_envs_gymnasium`` 0.6.0 as it ships.

Its environments are vendored (``domains/_vendor/pybullet_envs_gymnasium``, unchanged but for
relative imports) so that the engine can come from ``pybullet`` 3.2.7 on Python 3.11 and from
the fork ``pybullet-arm64`` 3.2.8 on 3.12+ (see docs/install.md); both give the same trajectories.

Parameters are written with ``pybullet`` calls after the wrapped env's own ``reset``:
that reset loads the robot (first call only; later resets keep the same bodies, so a
``changeDynamics`` would persist unless restored) and sets gravity back to 9.8.

Friction scales the lateral friction of every link of the robot. Bullet combines the
two bodies of a contact by multiplying their coefficients, so scaling the robot's links
(not the floor) scales every foot-ground contact by exactly the factor.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import os
import sys
from collections.abc import Iterator
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import EnvSpec

from domains.domain import Domain
from domains.parameters import Parameter
from domains.registry import register
from domains.splits import ant_splits, band_splits

_libc = ctypes.CDLL(None)


@contextlib.contextmanager
def quiet_c_output() -> Iterator[None]:
    """Silence what the pybullet C library prints (build time, ``argv[0]=``) on file descriptors 1 and 2.

    It writes to the descriptors directly, which would corrupt ``bench domains --json``.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    saved = {fd: os.dup(fd) for fd in (1, 2)}
    try:
        with open(os.devnull, "w") as devnull:
            for fd in saved:
                os.dup2(devnull.fileno(), fd)
            yield
    finally:
        _libc.fflush(None)  # C stdio buffers what it printed: flush it into /dev/null, not later
        for fd, copy in saved.items():
            os.dup2(copy, fd)
            os.close(copy)


with quiet_c_output():
    from domains._vendor.pybullet_envs_gymnasium.env_bases import MJCFBaseBulletEnv
    from domains._vendor.pybullet_envs_gymnasium.gym_locomotion_envs import AntBulletEnv
    from domains._vendor.pybullet_envs_gymnasium.gym_pendulum_envs import InvertedDoublePendulumBulletEnv
    from domains._vendor.pybullet_envs_gymnasium.robot_pendula import InvertedDoublePendulum

# The specs upstream's __init__ registers (the same ids, time limits and wrappers). capbench builds
# from these objects; the ids are also registered, unless a pybullet_envs_gymnasium imported
# beside capbench did it first, so that ``gymnasium.make(domain.raw_id)`` gives the raw env.
ANT_SPEC = EnvSpec("AntBulletEnv-v0", entry_point=AntBulletEnv, max_episode_steps=1000, reward_threshold=2500.0)
DOUBLE_PENDULUM_SPEC = EnvSpec(
    "InvertedDoublePendulumBulletEnv-v0",
    entry_point=InvertedDoublePendulumBulletEnv,
    max_episode_steps=1000,
    reward_threshold=9100.0,
)
for _spec in (ANT_SPEC, DOUBLE_PENDULUM_SPEC):
    if _spec.id not in gym.registry:
        gym.register(
            _spec.id,
            entry_point=f"{_spec.entry_point.__module__}:{_spec.entry_point.__qualname__}",
            max_episode_steps=_spec.max_episode_steps,
            reward_threshold=_spec.reward_threshold,
        )

CART_FORCE = 200.0  # the literal inside InvertedDoublePendulum.apply_action


class ScalableCartDoublePendulum(InvertedDoublePendulum):
    """The shipped robot with its cart force as an attribute instead of the literal 200."""

    cart_force = CART_FORCE

    def apply_action(self, a: Any) -> None:
        assert np.isfinite(a).all()
        self.slider.set_motor_torque(self.cart_force * float(np.clip(a[0], -1, +1)))


class ScalableForceDoublePendulumBulletEnv(InvertedDoublePendulumBulletEnv):
    """InvertedDoublePendulumBulletEnv with :class:`ScalableCartDoublePendulum`; all else as shipped."""

    def __init__(self, render_mode: str | None = None) -> None:
        self.robot = ScalableCartDoublePendulum()
        MJCFBaseBulletEnv.__init__(self, self.robot, render_mode)
        self.stateId = -1


def _connected(env: gym.Env) -> gym.Env:
    # The Bullet client connects and loads the robot on the first reset; do it now, quietly,
    # so that the bodies exist (and their nominal values can be read) before any draw.
    with quiet_c_output():
        env.reset()
    return env


def _build_ant(seed: int | None = None, **kwargs: Any) -> gym.Env:
    return _connected(gym.make(ANT_SPEC, **kwargs))


def _build_double_pendulum(seed: int | None = None, **kwargs: Any) -> gym.Env:
    spec = dataclasses.replace(DOUBLE_PENDULUM_SPEC, entry_point=ScalableForceDoublePendulumBulletEnv)
    return _connected(gym.make(spec, **kwargs))


# --- reading and writing the engine ------------------------------------------------------------


def _part(u: Any, name: str) -> tuple[int, int]:
    part = u.robot.parts[name]
    return part.bodies[part.bodyIndex], part.bodyPartIndex


def _robot_links(u: Any) -> list[tuple[int, int]]:
    body = u.robot.robot_body.bodies[u.robot.robot_body.bodyIndex]
    return [(body, link) for link in range(-1, u._p.getNumJoints(body))]


def _read_friction(u: Any) -> np.ndarray:
    return np.array([u._p.getDynamicsInfo(b, link)[1] for b, link in _robot_links(u)])


def _write_friction(u: Any, values: np.ndarray) -> None:
    for (b, link), v in zip(_robot_links(u), values, strict=True):
        u._p.changeDynamics(b, link, lateralFriction=float(v))


def _mass_parameter(name: str, part: str, scales: str) -> Parameter:
    """Mass and the principal moments of inertia of one link, ``[m, Ixx, Iyy, Izz]``, scaled together.

    ``changeDynamics(mass=...)`` alone recomputes the inertia from the collision shape; writing the
    scaled inertia explicitly makes the change exact and the same as in the MuJoCo families.
    """

    def read(u: Any) -> np.ndarray:
        info = u._p.getDynamicsInfo(*_part(u, part))
        return np.array([info[0], *info[2]])

    def write(u: Any, value: np.ndarray) -> None:
        u._p.changeDynamics(*_part(u, part), mass=float(value[0]), localInertiaDiagonal=[float(v) for v in value[1:]])

    return Parameter(name, scales, f"changeDynamics(mass, localInertiaDiagonal) of link {part!r}", read, write)


def _read_gravity(u: Any) -> np.ndarray:
    return np.array(-u._p.getPhysicsEngineParameters()["gravityAccelerationZ"])


def _write_gravity(u: Any, value: np.ndarray) -> None:
    u._p.setGravity(0.0, 0.0, -float(value))


GRAVITY = Parameter(
    "gravity", "gravitational acceleration (m/s^2, downwards)", "setGravity(z)", _read_gravity, _write_gravity
)


def _attribute(obj: str, attr: str) -> tuple[Any, Any]:
    def read(u: Any) -> np.ndarray:
        return np.array(getattr(getattr(u, obj), attr))

    def write(u: Any, value: np.ndarray) -> None:
        setattr(getattr(u, obj), attr, float(value))

    return read, write


@register("pybullet/ant")
def ant() -> Domain:
    return Domain(
        id="pybullet/ant",
        description="PyBullet Ant (AntBulletEnv-v0, 28-d observation, 8 actuators, 1000 steps)",
        engine="pybullet",
        raw_id="AntBulletEnv-v0",
        build=_build_ant,
        parameters=(
            Parameter(
                "friction",
                "lateral friction of every robot link (contacts multiply it)",
                "changeDynamics(lateralFriction) of every robot link",
                _read_friction,
                _write_friction,
            ),
            _mass_parameter("torso_mass", "torso", "mass and inertia of the torso"),
            Parameter(
                "force",
                "actuator strength (torque = power * power_coef * action)",
                "robot.power",
                *_attribute("robot", "power"),
            ),
            GRAVITY,
        ),
        splits=ant_splits(),
        apply_after_reset=True,
    )


@register("pybullet/double_pendulum")
def double_pendulum() -> Domain:
    return Domain(
        id="pybullet/double_pendulum",
        description="PyBullet inverted double pendulum (InvertedDoublePendulumBulletEnv-v0, 9-d observation)",
        engine="pybullet",
        raw_id="InvertedDoublePendulumBulletEnv-v0",
        build=_build_double_pendulum,
        parameters=(
            _mass_parameter("pole1_mass", "pole", "mass and inertia of the lower pole"),
            _mass_parameter("pole2_mass", "pole2", "mass and inertia of the upper pole"),
            Parameter(
                "force",
                "the cart motor's force (200 * action as shipped)",
                "robot.cart_force",
                *_attribute("robot", "cart_force"),
            ),
            GRAVITY,
        ),
        splits=band_splits(("pole1_mass", "pole2_mass", "force", "gravity")),
        apply_after_reset=True,
    )
