"""A trained policy as data, and the one evaluator every capbench score comes from.

A :class:`Policy` is an actor's weights and nothing that names code: a stack of dense layers
(``x @ w + b``, an activation between them) and a *head* saying how the last layer's output
becomes an action in the environment's units:

- ``"squashed_gaussian"`` (SAC, CLAC, MIRL): the output is ``[mean, log_std]``; the log std is
  clamped to SB3's ``[-20, 2]``; the deterministic action is ``tanh(mean)``, the stochastic one
  ``tanh(mean + std * eps)`` with ``eps`` from the member's own torch generator;
- ``"tanh"`` (TD3, DDPG): the action is ``tanh(output)`` in both modes (their ``predict``
  ignores ``deterministic``).

Either is then mapped from ``[-1, 1]`` to ``[low, high]`` as SB3's ``unscale_action`` does.

:class:`PolicyStack` evaluates K policies of one shape at once, one ``torch.baddbmm`` per layer
in float32, exactly the arithmetic of the population trainer's stacked actor (it shares
:func:`forward` and :func:`actions` with :class:`algos.population.Population`). Member k's
actions do not depend on which other members are stacked with it (``baddbmm`` computes each
matrix of the batch on its own; ``tests/algos/test_policy.py`` checks it), so a leaderboard entry's
policies re-evaluated on their own give the numbers the run stored.

Archives (:func:`to_bytes` / :func:`from_bytes`) are ``.npz`` files read with ``allow_pickle=False``: arrays and one
JSON text, never code.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th
from torch import nn

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # SB3's clamp of the actor's log std
HEADS = ("squashed_gaussian", "tanh")
ACTIVATIONS: dict[str, Any] = {
    "relu": th.relu,
    "tanh": th.tanh,
    "elu": nn.functional.elu,
    "leaky_relu": nn.functional.leaky_relu,
    "silu": nn.functional.silu,
}
_MODULES = {nn.ReLU: "relu", nn.Tanh: "tanh", nn.ELU: "elu", nn.LeakyReLU: "leaky_relu", nn.SiLU: "silu"}
_DEFAULTS = {nn.ELU: ("alpha", 1.0), nn.LeakyReLU: ("negative_slope", 0.01)}
MAX_LAYERS = 16
MAX_WIDTH = 4096


class PolicyError(ValueError):
    """A policy that cannot be exported, stacked or read (the message says why)."""


@dataclass(frozen=True)
class Policy:
    """Dense layers ``weights[i]: [in, out]``, ``biases[i]: [out]`` (float32), an activation, a head, and the
    action bounds (float32, as the environment's action space holds them)."""

    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    activation: str
    head: str
    low: np.ndarray
    high: np.ndarray

    def __post_init__(self) -> None:
        if self.activation not in ACTIVATIONS:
            raise PolicyError(f"unknown activation {self.activation!r}; known: {', '.join(ACTIVATIONS)}")
        if self.head not in HEADS:
            raise PolicyError(f"unknown head {self.head!r}; known: {', '.join(HEADS)}")
        if not self.weights or len(self.weights) != len(self.biases) or len(self.weights) > MAX_LAYERS:
            raise PolicyError(f"{len(self.weights)} weight matrices and {len(self.biases)} bias vectors")
        width = None
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            if w.dtype != np.float32 or b.dtype != np.float32 or w.ndim != 2 or b.shape != (w.shape[1],):
                raise PolicyError(f"layer {i}: weights {w.dtype}{w.shape} and bias {b.dtype}{b.shape} do not fit")
            if width is not None and w.shape[0] != width:
                raise PolicyError(f"layer {i} takes {w.shape[0]} inputs but layer {i - 1} gives {width}")
            if max(w.shape) > MAX_WIDTH:
                raise PolicyError(f"layer {i} is {w.shape[0]} x {w.shape[1]}, wider than {MAX_WIDTH}")
            if not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
                raise PolicyError(f"layer {i} holds a non-finite weight")
            width = w.shape[1]
        if self.head == "squashed_gaussian" and width % 2:
            raise PolicyError(f"a squashed Gaussian head gives [mean, log_std]: {width} outputs is odd")
        act = self.action_dim
        if self.low.shape != (act,) or self.high.shape != (act,) or self.low.dtype != np.float32:
            raise PolicyError(f"action bounds {self.low.shape} / {self.high.shape} for {act} action dimensions")
        if not (np.all(np.isfinite(self.low)) and np.all(np.isfinite(self.high)) and np.all(self.low < self.high)):
            raise PolicyError("the action bounds must be finite with low < high")

    @property
    def obs_dim(self) -> int:
        return int(self.weights[0].shape[0])

    @property
    def action_dim(self) -> int:
        out = int(self.weights[-1].shape[1])
        return out // 2 if self.head == "squashed_gaussian" else out

    @property
    def form(self) -> tuple:
        """What must agree for policies to be stacked: shapes, activation, head."""
        return (tuple(w.shape for w in self.weights), self.activation, self.head)

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        arrays = {f"{prefix}w{i}": w for i, w in enumerate(self.weights)}
        arrays |= {f"{prefix}b{i}": b for i, b in enumerate(self.biases)}
        return arrays | {f"{prefix}low": self.low, f"{prefix}high": self.high}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], activation: str, head: str, prefix: str = "") -> Policy:
        depth = 0
        while f"{prefix}w{depth}" in arrays and depth <= MAX_LAYERS:
            depth += 1
        try:
            return cls(
                tuple(arrays[f"{prefix}w{i}"] for i in range(depth)),
                tuple(arrays[f"{prefix}b{i}"] for i in range(depth)),
                activation,
                head,
                arrays[f"{prefix}low"],
                arrays[f"{prefix}high"],
            )
        except KeyError as err:
            raise PolicyError(f"array {err.args[0]!r} is missing") from None


# --- the arithmetic, shared with the population trainer ------------------------------------------


def forward(x: th.Tensor, weights: Sequence[th.Tensor], biases: Sequence[th.Tensor], activation: Any) -> th.Tensor:
    """``x [K, B, in] -> [K, B, out]``: one ``baddbmm`` per layer, ``activation`` between layers."""
    last = len(weights) - 1
    for w, b in zip(weights[:last], biases[:last], strict=True):
        x = activation(th.baddbmm(b, x, w))
    return th.baddbmm(biases[last], x, weights[last])


def actions(
    out: th.Tensor, head: str, action_dim: int, deterministic: bool, noise: Any, low: np.ndarray, high: np.ndarray
) -> np.ndarray:
    """Actions ``[K, act]`` (float32, the environment's units) from the last layer's output ``[K, 1, out]``.

    ``noise()`` gives ``eps [K, act]`` for a stochastic squashed-Gaussian action.
    """
    return squash(out[:, 0], head, action_dim, deterministic, noise, low, high)


def squash(
    out: th.Tensor, head: str, action_dim: int, deterministic: bool, noise: Any, low: np.ndarray, high: np.ndarray
) -> np.ndarray:
    """Actions ``[..., act]`` from the last layer's output ``[..., out]`` (any leading shape): the head's mean, plus
    ``noise() * std`` (``noise()`` of the same leading shape) for a stochastic squashed-Gaussian action."""
    if head == "squashed_gaussian":
        mean = out[..., :action_dim]
        log_std = th.clamp(out[..., action_dim:], LOG_STD_MIN, LOG_STD_MAX)
        if not deterministic:
            mean = mean + noise() * (th.ones_like(mean) * log_std.exp())
        pre = mean
    else:
        pre = out
    return unscale(th.tanh(pre).float().cpu().numpy(), low, high)


def unscale(scaled: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Actions in ``[-1, 1]`` mapped to ``[low, high]`` as SB3's ``unscale_action`` does, in float64, then
    float32: the one mapping of evaluation and of both trainers' collection."""
    low64, high64 = np.asarray(low, np.float64), np.asarray(high, np.float64)
    return (low64 + 0.5 * (scaled + 1.0) * (high64 - low64)).astype(np.float32)


class PolicyStack:
    """K policies of one form, evaluated together: :meth:`predict` maps ``[K, obs]`` to ``[K, act]``."""

    def __init__(self, policies: Sequence[Policy]) -> None:
        if not policies:
            raise PolicyError("a stack needs at least one policy")
        first = policies[0]
        for p in policies:
            if p.form != first.form:
                raise PolicyError(f"policies of different forms cannot be stacked: {p.form} vs {first.form}")
        self.K, self.head, self.action_dim = len(policies), first.head, first.action_dim
        self.activation = ACTIVATIONS[first.activation]
        self.weights = [th.as_tensor(np.stack([p.weights[i] for p in policies])) for i in range(len(first.weights))]
        self.biases = [
            th.as_tensor(np.stack([p.biases[i] for p in policies]))[:, None, :] for i in range(len(first.biases))
        ]
        self.low, self.high = first.low, first.high
        for p in policies[1:]:
            if not (np.array_equal(p.low, first.low) and np.array_equal(p.high, first.high)):
                raise PolicyError("policies with different action bounds cannot be stacked")
        self.generators = [th.Generator().manual_seed(0) for _ in policies]

    def members(self, lo: int, hi: int) -> PolicyStack:
        """Members ``lo`` to ``hi - 1`` alone, as a stack sharing this one's tensors: its forward gives, to the bit,
        their rows of the whole stack's (each member is its own matrix product in the batched one)."""
        part = object.__new__(PolicyStack)
        part.head, part.action_dim, part.activation = self.head, self.action_dim, self.activation
        part.low, part.high = self.low, self.high
        part.K = hi - lo
        part.weights = [w[lo:hi] for w in self.weights]
        part.biases = [b[lo:hi] for b in self.biases]
        part.generators = self.generators[lo:hi]
        return part

    def seed_noise(self, seeds: Sequence[int]) -> None:
        """Start every member's noise stream (a stochastic episode's start)."""
        self.generators = [th.Generator().manual_seed(int(s)) for s in seeds]

    def seed_noise_all(self, seed: int) -> None:
        """Start every member's noise stream from one seed (an evaluation episode's: the same for every member)."""
        self.seed_noise([seed] * self.K)

    def _noise(self) -> th.Tensor:
        return th.stack([th.randn(1, self.action_dim, generator=g) for g in self.generators])[:, 0]

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        x = th.as_tensor(np.asarray(obs, np.float32).reshape(self.K, 1, -1))
        with th.no_grad():
            out = forward(x, self.weights, self.biases, self.activation)
            return actions(out, self.head, self.action_dim, deterministic, self._noise, self.low, self.high)

    def predict_draws(
        self, obs: np.ndarray, deterministic: bool = True, generators: Sequence[th.Generator] | None = None
    ) -> np.ndarray:
        """``[K, B, obs] -> [K, B, act]``: each member on B draws at once (one ``[K, B]`` forward per layer).
        ``generators``: one per (member, draw), member-major, each giving its episode's noise as
        :meth:`predict`'s member generator would (a stochastic action)."""
        x = th.as_tensor(np.asarray(obs, np.float32).reshape(self.K, -1, obs.shape[-1]))
        width = x.shape[1]

        def noise() -> th.Tensor:
            assert generators is not None and len(generators) == self.K * width, "one generator per (member, draw)"
            eps = th.stack([th.randn(1, self.action_dim, generator=g) for g in generators])[:, 0]
            return eps.reshape(self.K, width, self.action_dim)

        with th.no_grad():
            out = forward(x, self.weights, self.biases, self.activation)
            return squash(out, self.head, self.action_dim, deterministic, noise, self.low, self.high)


# --- from SB3 models ------------------------------------------------------------------------------


def activation_name(module: nn.Module) -> str:
    """The name :class:`Policy` gives an activation module (``nn.ReLU()`` -> ``"relu"``)."""
    kind = type(module)
    if kind not in _MODULES:
        raise PolicyError(f"activation {kind.__name__} is not one capbench exports ({', '.join(ACTIVATIONS)})")
    default = _DEFAULTS.get(kind)
    if default is not None and getattr(module, default[0]) != default[1]:
        raise PolicyError(f"{kind.__name__} with {default[0]} {getattr(module, default[0])}")
    return _MODULES[kind]


def _dense(modules: Sequence[nn.Module], where: str) -> tuple[list[nn.Linear], str | None]:
    """The Linear layers of ``Linear, act, Linear, act, ...`` and the activation's name (None: no activation)."""
    linears, names = [], set()
    for m in modules:
        if isinstance(m, nn.Linear):
            if m.bias is None:
                raise PolicyError(f"{where}: a Linear layer without a bias")
            linears.append(m)
        elif type(m) in _MODULES:
            try:
                names.add(activation_name(m))
            except PolicyError as err:
                raise PolicyError(f"{where}: {err}") from None
        elif not isinstance(m, nn.Sequential | nn.Flatten | nn.Identity):
            raise PolicyError(f"{where}: a {type(m).__name__} layer (capbench exports dense layers only)")
    if len(names) > 1:
        raise PolicyError(f"{where}: mixed activations {sorted(names)}")
    return linears, next(iter(names), None)


def _bounds(model: Any) -> tuple[np.ndarray, np.ndarray]:
    space = model.action_space
    low, high = np.asarray(space.low, np.float32).reshape(-1), np.asarray(space.high, np.float32).reshape(-1)
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        raise PolicyError("an unbounded action space")
    return low, high


def _as_numpy(layers: Sequence[nn.Linear]) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    with th.no_grad():
        weights = tuple(np.ascontiguousarray(m.weight.detach().cpu().float().numpy().T) for m in layers)
        biases = tuple(m.bias.detach().cpu().float().numpy().copy() for m in layers)
    return weights, biases


def _check_stock(model: Any, name: str) -> None:
    """An agent that acts through code of its own (an overridden ``predict``, policy or actor forward) is
    evaluated through that code, never through an export that would skip it."""
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.policies import BasePolicy
    from stable_baselines3.sac import policies as sac
    from stable_baselines3.td3 import policies as td3

    stock = [
        (type(model).predict, BaseAlgorithm.predict, "predict"),
        (type(model.policy).predict, BasePolicy.predict, "its policy's predict"),
    ]
    if isinstance(model.policy, sac.SACPolicy):
        stock += [
            (type(model.policy)._predict, sac.SACPolicy._predict, "its policy's _predict"),
            (type(model.actor).forward, sac.Actor.forward, "its actor's forward"),
            (type(model.actor).get_action_dist_params, sac.Actor.get_action_dist_params, "its actor's distribution"),
        ]
    elif isinstance(model.policy, td3.TD3Policy):
        stock += [
            (type(model.policy)._predict, td3.TD3Policy._predict, "its policy's _predict"),
            (type(model.actor).forward, td3.Actor.forward, "its actor's forward"),
        ]
    else:
        raise PolicyError(f"{name}: a {type(model.policy).__name__}, not SB3's SAC or TD3 policy")
    for mine, theirs, what in stock:
        if mine is not theirs:
            raise PolicyError(f"{name} overrides {what}, so it is evaluated through its own code")


def export(model: Any) -> Policy:
    """The actor of an SB3 SAC-family model (SAC, capbench's CLAC / SAC / MIRL) or of TD3 / DDPG as a
    :class:`Policy`; :class:`PolicyError` saying why for anything else (another architecture, gSDE, a
    features extractor that is not a plain flatten, image observations)."""
    from gymnasium import spaces
    from stable_baselines3.common.torch_layers import FlattenExtractor

    actor = getattr(model, "actor", None)
    name = type(model).__name__
    if actor is None:
        raise PolicyError(f"{name} has no actor (capbench exports the actors of SAC- and TD3-family agents)")
    if not isinstance(model.observation_space, spaces.Box) or len(model.observation_space.shape) != 1:
        raise PolicyError(f"{name}: observation space {model.observation_space} is not a flat Box")
    if not isinstance(model.action_space, spaces.Box) or len(model.action_space.shape) != 1:
        raise PolicyError(f"{name}: action space {model.action_space} is not a flat Box")
    if not isinstance(getattr(actor, "features_extractor", None), FlattenExtractor):
        raise PolicyError(f"{name}: a features extractor other than SB3's FlattenExtractor")
    if getattr(actor, "normalize_images", False) and model.observation_space.dtype == np.uint8:
        raise PolicyError(f"{name}: image observations")
    _check_stock(model, name)
    low, high = _bounds(model)
    if hasattr(actor, "latent_pi") and hasattr(actor, "mu") and hasattr(actor, "log_std"):  # SAC's Actor
        if getattr(actor, "use_sde", False) or not isinstance(actor.log_std, nn.Linear):
            raise PolicyError(f"{name}: gSDE (use_sde) actors are not exported")
        trunk, activation = _dense(list(actor.latent_pi), f"{name}.actor.latent_pi")
        mu, log_std = actor.mu, actor.log_std
        if not isinstance(mu, nn.Linear):
            raise PolicyError(f"{name}: the actor's mean layer is a {type(mu).__name__}")
        head = nn.Linear(mu.in_features, mu.out_features + log_std.out_features)
        with th.no_grad():
            head.weight.copy_(th.cat([mu.weight, log_std.weight]).float())
            head.bias.copy_(th.cat([mu.bias, log_std.bias]).float())
        weights, biases = _as_numpy([*trunk, head])
        return Policy(weights, biases, activation or "relu", "squashed_gaussian", low, high)
    if isinstance(getattr(actor, "mu", None), nn.Sequential):  # TD3's / DDPG's Actor: Linear ... Linear, Tanh
        layers = list(actor.mu)
        if not layers or not isinstance(layers[-1], nn.Tanh):
            raise PolicyError(f"{name}: the actor does not end in tanh")
        dense, activation = _dense(layers[:-1], f"{name}.actor.mu")
        if not dense or not isinstance(layers[-2], nn.Linear):
            raise PolicyError(f"{name}: the actor's last layer before tanh is not Linear")
        weights, biases = _as_numpy(dense)
        return Policy(weights, biases, activation or "relu", "tanh", low, high)
    raise PolicyError(f"{name}: an actor capbench does not know how to export ({type(actor).__name__})")


# --- files -----------------------------------------------------------------------------------------


def to_bytes(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> bytes:
    """An ``.npz`` of ``arrays`` plus ``meta`` as JSON text (key ``meta``)."""
    buffer = io.BytesIO()
    np.savez(buffer, meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)
    return buffer.getvalue()


#: a policy archive holds each policy's few weight arrays as stored (uncompressed) ``.npy`` members, so what
#: its arrays take in memory is about its size; one that would take more than this many times its size (a
#: deflated run of zeros: a "zip bomb") or more than :data:`MAX_ARRAY_BYTES` in all is refused before any of
#: it is decompressed
MAX_EXPANSION = 4
MAX_ARRAY_BYTES = 256 * 1024 * 1024  # 20 seeds of the paper's 256x256 actor are ~5.5 MB
_NPY_DTYPES = ("<f4", "<f8", "<U")  # weights, and the meta text


def _declared_bytes(archive: zipfile.ZipFile) -> int:
    """What the archive's arrays take once read, from each member's ``.npy`` header (read alone: a member is
    decompressed only as far as its header); :class:`PolicyError` for a member that is not a plain array."""
    total = 0
    for info in archive.infolist():
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED) or not info.filename.endswith(".npy"):
            raise PolicyError(f"member {info.filename!r} is not a stored or deflated .npy array")
        with archive.open(info) as member:
            try:
                version = np.lib.format.read_magic(member)
                read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
                shape, fortran, dtype = read(member, max_header_size=10_000)
            except (ValueError, OSError, SyntaxError) as err:
                raise PolicyError(f"member {info.filename!r}: not a .npy array ({err})") from None
        if not dtype.str.startswith(_NPY_DTYPES) or dtype.hasobject or fortran:
            raise PolicyError(f"member {info.filename!r}: an array of {dtype}, not of floats")
        size = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize if shape else dtype.itemsize
        if size < 0 or size > info.file_size:
            raise PolicyError(
                f"member {info.filename!r}: its header declares {size} bytes, the member {info.file_size}"
            )
        total += info.file_size
    return total


def from_bytes(data: bytes) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays and ``meta`` of :func:`to_bytes`'s output; :class:`PolicyError` if it is not one, or if its
    arrays would take more memory than :data:`MAX_EXPANSION` times its size or :data:`MAX_ARRAY_BYTES` (checked
    from the members' headers before any array is read)."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            total = _declared_bytes(archive)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError, ValueError) as err:
        raise PolicyError(f"not a policy archive ({type(err).__name__}: {err})") from None
    cap = min(MAX_ARRAY_BYTES, MAX_EXPANSION * len(data) + 65_536)
    if total > cap:
        raise PolicyError(
            f"its arrays would take {total:,} bytes once read, more than {cap:,} for an archive of {len(data):,} "
            "bytes (a policy archive stores its arrays uncompressed; this one expands like a zip bomb)"
        )
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as archive:
            arrays = {key: archive[key] for key in archive.files}
        meta = json.loads(str(arrays.pop("meta")))
    except Exception as err:  # a damaged archive raises zipfile's, numpy's or json's own errors
        raise PolicyError(f"not a policy archive ({type(err).__name__}: {err})") from None
    if not isinstance(meta, dict):
        raise PolicyError("the archive's meta is not a mapping")
    return arrays, meta


def digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()
