"""MuJoCo ports: gymnasium's Ant-v5 and InvertedDoublePendulum-v5, edited in place.

Parameters are written into ``model`` before the wrapped env's ``reset``: model fields
survive a reset, and ``mj_setConst`` recomputes the constants MuJoCo derives from
masses (subtree masses, inverse weights used by the contact solver) before ``mj_resetData``
starts the episode, exactly as if the model had been compiled with the new values.

Friction scales the sliding friction of every geom, the floor included: MuJoCo combines
the two geoms of a contact by taking the larger coefficient, so scaling only the robot
would leave contacts with the floor (friction 1.0) unchanged below factor 1.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from domains.domain import Domain
from domains.parameters import Parameter
from domains.registry import register
from domains.splits import ant_splits, band_splits


def _settle(u: Any) -> None:
    mujoco.mj_setConst(u.model, u.data)


def _read_friction(u: Any) -> np.ndarray:
    return u.model.geom_friction[:, 0].copy()


def _write_friction(u: Any, values: np.ndarray) -> None:
    u.model.geom_friction[:, 0] = values


def mass_parameter(name: str, body: str, scales: str) -> Parameter:
    """Mass and the principal moments of inertia of ``body``, ``[m, Ixx, Iyy, Izz]``, scaled together:
    a heavier body of the same shape, as PyBullet's ``changeDynamics(mass=...)`` makes it."""

    def read(u: Any) -> np.ndarray:
        b = u.model.body(body).id
        return np.concatenate([[u.model.body_mass[b]], u.model.body_inertia[b]])

    def write(u: Any, value: np.ndarray) -> None:
        b = u.model.body(body).id
        u.model.body_mass[b] = float(value[0])
        u.model.body_inertia[b] = value[1:]

    return Parameter(name, scales, f"model.body_mass[{body!r}], model.body_inertia[{body!r}]", read, write)


def _read_gear(u: Any) -> np.ndarray:
    return u.model.actuator_gear[:, 0].copy()


def _write_gear(u: Any, values: np.ndarray) -> None:
    u.model.actuator_gear[:, 0] = values


def _read_gravity(u: Any) -> np.ndarray:
    return np.array(-u.model.opt.gravity[2])


def _write_gravity(u: Any, value: np.ndarray) -> None:
    u.model.opt.gravity[2] = -float(value)


FRICTION = Parameter(
    "friction",
    "sliding friction of every geom, floor included (contacts take the max)",
    "model.geom_friction[:, 0]",
    _read_friction,
    _write_friction,
)
FORCE = Parameter(
    "force",
    "actuator strength (gear of every actuator)",
    "model.actuator_gear[:, 0]",
    _read_gear,
    _write_gear,
)
GRAVITY = Parameter(
    "gravity",
    "gravitational acceleration (m/s^2, downwards)",
    "model.opt.gravity[2]",
    _read_gravity,
    _write_gravity,
)


def _builder(raw_id: str) -> Any:
    def build(seed: int | None = None, **kwargs: Any) -> gym.Env:
        return gym.make(raw_id, **kwargs)

    return build


@register("mujoco/ant")
def ant() -> Domain:
    return Domain(
        id="mujoco/ant",
        description="MuJoCo Ant (gymnasium Ant-v5, 105-d observation with contact forces, 8 actuators)",
        engine="mujoco",
        raw_id="Ant-v5",
        build=_builder("Ant-v5"),
        parameters=(
            FRICTION,
            mass_parameter("torso_mass", "torso", "mass and inertia of the torso"),
            FORCE,
            GRAVITY,
        ),
        splits=ant_splits(),
        apply_after_reset=False,
        settle=_settle,
    )


@register("mujoco/double_pendulum")
def double_pendulum() -> Domain:
    return Domain(
        id="mujoco/double_pendulum",
        description="MuJoCo inverted double pendulum (gymnasium InvertedDoublePendulum-v5, 9-d observation)",
        engine="mujoco",
        raw_id="InvertedDoublePendulum-v5",
        build=_builder("InvertedDoublePendulum-v5"),
        parameters=(
            mass_parameter("pole1_mass", "pole", "mass and inertia of the lower pole"),
            mass_parameter("pole2_mass", "pole2", "mass and inertia of the upper pole"),
            FORCE,
            GRAVITY,
        ),
        splits=band_splits(("pole1_mass", "pole2_mass", "force", "gravity")),
        apply_after_reset=False,
        settle=_settle,
    )
