"""Checkpoints are data, never code.

A job's checkpoint after chunk ``k`` is the directory ``checkpoints/<job>/chunk-<k>/``:

- ``state.pt``: the agent's tensors (every state dict SB3 would save: networks, optimisers,
  and its torch variables such as a coefficient or CLAC's marginal), read back with
  ``torch.load(weights_only=True)``, which refuses anything but tensors and plain containers;
- ``replay.npz``: the filled part of the replay buffer only, read with ``allow_pickle=False``;
- ``progress.json``: the chunk, the training curve, the agent's plain attributes (counters such
  as ``num_timesteps``, the state of its numpy generators) and the buffer's position;
- ``digests.json``: the SHA-256 of the three files, written last.

Nothing in a checkpoint names code. The agent is rebuilt from the run's resolved suite (its
agent name and constructor overrides, as :class:`bench.plan.suite.Job` carries them), and the
checkpoint only fills its tensors, counters and buffer. A checkpoint that fails its digests or
does not load is set aside (renamed ``chunk-<k>.bad-<n>``) and the job resumes from the one
before it, or starts over; the caller reports which.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.save_util import recursive_getattr, recursive_setattr

STATE, REPLAY, PROGRESS, DIGESTS = "state.pt", "replay.npz", "progress.json", "digests.json"
FILES = (STATE, REPLAY, PROGRESS)
CHUNK = re.compile(r"^chunk-(\d+)$")
KEEP = 2  # the newest checkpoint and the one before it, to fall back to if the newest is damaged


class CheckpointError(Exception):
    """A checkpoint that fails its digests or does not load."""


@dataclass
class Loaded:
    chunk: int
    progress: dict[str, Any]
    notes: list[str]


def sha256(path: Path) -> str:
    """A file's SHA-256, read in 1 MB blocks."""
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _plain(value: Any) -> bool:
    return value is None or isinstance(value, bool | int | float | str)


# --- the agent's state as data -------------------------------------------------------------------


def agent_state(agent: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(tensors, attributes)``: what a resumed agent needs, as tensors and JSON-able values."""

    _, variables = agent._get_torch_save_params()
    tensors = {
        "params": agent.get_parameters(),
        "variables": {name: recursive_getattr(agent, name).detach().cpu() for name in variables},
    }
    excluded = set(agent._excluded_save_params())
    plain, generators = {}, {}
    for key, value in vars(agent).items():
        if key in excluded:
            continue
        if isinstance(value, np.random.Generator):
            generators[key] = value.bit_generator.state
        elif isinstance(value, np.generic) and _plain(value.item()):
            plain[key] = value.item()
        elif _plain(value):
            plain[key] = value
    return tensors, {"plain": plain, "generators": generators}


def restore_agent(agent: Any, tensors: dict[str, Any], attributes: dict[str, Any]) -> None:
    """Fill a freshly built agent from :func:`agent_state`'s output; only names it already has."""

    agent.set_parameters(tensors["params"], exact_match=True, device=agent.device)
    _, variables = agent._get_torch_save_params()
    if set(tensors["variables"]) != set(variables):
        raise CheckpointError(f"torch variables {sorted(tensors['variables'])} are not the agent's {sorted(variables)}")
    for name, value in tensors["variables"].items():
        current = recursive_getattr(agent, name)
        if current.shape != value.shape and value.squeeze().shape == current.squeeze().shape:
            value = value.reshape(current.shape)  # written before one agent held a member axis of 1 (2026-12-23)
        if current.shape != value.shape:
            raise CheckpointError(f"{name} has shape {tuple(value.shape)}, the agent's {tuple(current.shape)}")
        recursive_setattr(agent, f"{name}.data", value.to(current.device, current.dtype))
    own = vars(agent)
    for key, value in attributes["plain"].items():
        if key in own and _plain(own[key]) and _plain(value):
            setattr(agent, key, value)
    for key, state in attributes["generators"].items():
        if isinstance(own.get(key), np.random.Generator):
            own[key].bit_generator.state = state


# --- the replay buffer as arrays -----------------------------------------------------------------


def buffer_arrays(buffer: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The filled rows of every per-transition array of an SB3 buffer, and its position."""
    size = buffer.buffer_size
    rows = size if buffer.full else min(buffer.pos + 1, size)  # +1: optimize_memory_usage keeps s' one row on
    arrays: dict[str, np.ndarray] = {}
    for key, value in vars(buffer).items():
        if isinstance(value, np.ndarray) and value.ndim and value.shape[0] == size:
            arrays[key] = value[:rows]
        elif isinstance(value, dict):
            for sub, array in value.items():
                if isinstance(array, np.ndarray) and array.ndim and array.shape[0] == size:
                    arrays[f"{key}/{sub}"] = array[:rows]
    return arrays, {"pos": int(buffer.pos), "full": bool(buffer.full), "rows": rows}


def restore_buffer(buffer: Any, arrays: dict[str, np.ndarray], position: dict[str, Any]) -> None:
    rows = position["rows"]
    if rows > buffer.buffer_size:
        raise CheckpointError(f"the saved buffer has {rows} rows; this agent's holds {buffer.buffer_size}")
    for key, saved in arrays.items():
        name, _, sub = key.partition("/")
        target = getattr(buffer, name, None)
        if sub and isinstance(target, dict):
            target = target.get(sub)
        if not isinstance(target, np.ndarray) or target.shape[1:] != saved.shape[1:] or len(saved) != rows:
            raise CheckpointError(f"replay array {key!r} does not fit this agent's buffer")
        target[:rows] = saved
    buffer.pos, buffer.full = int(position["pos"]), bool(position["full"])


# --- writing and reading -------------------------------------------------------------------------


def save(root: Path, chunk: int, trainer: Any, progress: dict[str, Any]) -> Path:
    """Write chunk ``chunk``'s checkpoint atomically (a temporary folder renamed into place).

    ``trainer`` is a :class:`bench.worker.trainers.Trainer`: its ``state()`` gives the four parts (an SB3
    agent's state dicts and plain attributes, or a population's stacked tensors and its members'
    generator states; the replay rows and their position), written to the same four files.
    """

    tmp = root / f"chunk-{chunk}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    tensors, attributes, arrays, position = trainer.state()
    th.save(tensors, tmp / STATE)
    with (tmp / REPLAY).open("wb") as f:
        np.savez(f, **arrays)
    (tmp / PROGRESS).write_text(json.dumps({**progress, "chunk": chunk, "attributes": attributes, "buffer": position}))
    (tmp / DIGESTS).write_text(json.dumps({name: sha256(tmp / name) for name in FILES}))
    final = root / f"chunk-{chunk}"
    shutil.rmtree(final, ignore_errors=True)
    os.replace(tmp, final)
    for _, old in _chunks(root)[:-KEEP]:
        shutil.rmtree(old, ignore_errors=True)
    return final


def _chunks(root: Path) -> list[tuple[int, Path]]:
    if not root.is_dir():
        return []
    return sorted((int(m.group(1)), p) for p in root.iterdir() if (m := CHUNK.match(p.name)) and p.is_dir())


def _read(path: Path, agent: Any) -> dict[str, Any]:
    """Check the digests and the values, then fill ``agent``; return the progress record."""

    try:
        digests = json.loads((path / DIGESTS).read_text())
    except (OSError, ValueError) as err:
        raise CheckpointError(f"no readable {DIGESTS} ({err}); it is not a checkpoint of this capbench") from None
    if not isinstance(digests, dict):
        raise CheckpointError(f"{DIGESTS} is not a mapping of file names to digests")
    # a finished job's final checkpoint has its buffer dropped (drop_replay) and its digest with it
    expected = [name for name in FILES if name != REPLAY or REPLAY in digests]
    for name in expected:
        if not (path / name).is_file():
            raise CheckpointError(f"{name} is missing")
        if digests.get(name) != sha256(path / name):
            raise CheckpointError(f"{name} does not match its digest (damaged or edited)")
    try:
        progress = json.loads((path / PROGRESS).read_text())
        tensors = th.load(path / STATE, map_location="cpu", weights_only=True)
        arrays = None
        if REPLAY in expected:
            with np.load(path / REPLAY, allow_pickle=False) as replay:
                arrays = {key: replay[key] for key in replay.files}
        impossible = _impossible(progress, path, agent)
        if impossible:
            raise CheckpointError(f"it holds impossible values: {impossible}")
        agent.restore(tensors, progress["attributes"], arrays, progress["buffer"] if arrays is not None else None)
        progress["has_replay"] = REPLAY in expected
    except CheckpointError:
        raise
    except Exception as err:  # whatever a damaged file raises (zipfile's BadZipFile, torch's, ...)
        raise CheckpointError(f"it does not load: {type(err).__name__}: {err}") from None
    return progress


def _count(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _finite(value: Any) -> bool:
    """A finite number (JSON's int or float), not a bool."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _impossible(progress: Any, path: Path, agent: Any) -> str | None:
    """What in a checkpoint's progress record cannot be (a digest can be recomputed over edited files):
    counters that are not non-negative integers, another chunk's number, a buffer position outside the
    buffer, training seconds that are not a non-negative number, a training curve with a non-finite or
    malformed point. ``None`` when all is possible."""
    if not isinstance(progress, dict) or not isinstance(progress.get("attributes"), dict):
        return "the progress record is not a mapping with attributes"
    match = CHUNK.match(path.name)
    if match is None or progress.get("chunk") != int(match.group(1)):
        return f"chunk {progress.get('chunk')!r} in the folder {path.name}"
    timesteps = progress.get("timesteps")
    attributes = progress["attributes"]
    counted = agent.counted_timesteps(attributes)
    if not _count(timesteps) or (counted is not None and counted != timesteps):
        return f"timesteps {timesteps!r} (the agent's counter: {counted!r})"
    size = agent.buffer_size
    position = progress.get("buffer")
    if not isinstance(position, dict):
        return "no buffer position"
    pos, rows, full = position.get("pos"), position.get("rows"), position.get("full")
    if not (_count(pos) and _count(rows) and isinstance(full, bool) and pos <= size and rows <= size):
        return f"buffer position {pos!r} / rows {rows!r} / full {full!r} in a buffer of {size}"
    if (full and rows != size) or (not full and rows not in (pos, pos + 1)):
        return f"buffer rows {rows} do not match its position {pos} (full: {full})"
    seconds = progress.get("train_s", 0.0)  # absent in checkpoints written before it was recorded
    if not (_finite(seconds) and seconds >= 0):
        return f"training seconds {seconds!r}"
    if "curves" not in progress and "curve" not in progress:  # a per-job checkpoint of old holds one "curve"
        return "no training curve (curves)"
    curves = progress["curves"] if "curves" in progress else [progress["curve"]]
    for curve in curves if isinstance(curves, list) else [None]:
        if not isinstance(curve, list):
            return "a training curve that is not a list"
        for point in curve:
            if not isinstance(point, list) or len(point) != 3 or not all(_finite(v) for v in point):
                return f"a training-curve point {str(point)[:60]}"
    return None


def set_aside(path: Path) -> Path:
    """Rename a bad checkpoint out of the way (kept for inspection, never read again)."""
    n = 0
    while (target := path.with_name(f"{path.name}.bad-{n}")).exists():
        n += 1
    os.replace(path, target)
    return target


def load_latest(root: Path, make_agent: Any) -> tuple[Any, Loaded | None]:
    """The trainer resumed from the newest checkpoint that loads, or a new one (``None``) if none does.

    ``make_agent()`` builds the trainer (:mod:`bench.worker.trainers`) from the run's suite; each candidate
    checkpoint gets a fresh one, so a half-restored trainer never survives a failed load. Anything set aside
    is in the notes.
    """
    notes: list[str] = []
    for chunk, path in reversed(_chunks(root)):
        agent = make_agent()
        try:
            progress = _read(path, agent)
        except CheckpointError as err:
            moved = set_aside(path)
            notes.append(f"checkpoint {path.name} set aside as {moved.name}: {err}")
            continue
        if notes:
            notes.append(f"resumed from the earlier checkpoint {path.name}")
        return agent, Loaded(chunk, progress, notes)
    if notes:
        notes.append("no usable checkpoint left: the job starts over")
        return make_agent(), Loaded(-1, {}, notes)
    return make_agent(), None


def trained_steps(root: Path) -> int:
    """The timesteps of the newest checkpoint under ``root`` whose progress record reads (0 where none does).

    For an estimate only (``bench run --dry-run``): the run itself also checks the checkpoint's digests and
    falls back to the one before if they fail, so it may resume a chunk earlier than this says.
    """
    for _, path in reversed(_chunks(root)):
        try:
            steps = json.loads((path / PROGRESS).read_text())["timesteps"]
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if _count(steps):
            return steps
    return 0


def drop_replay(root: Path) -> None:
    """A finished job needs no replay buffer: keep its final weights and progress, free the rest."""
    for _, path in _chunks(root)[:-1]:
        shutil.rmtree(path, ignore_errors=True)
    for _, path in _chunks(root):
        replay = path / REPLAY
        if replay.exists():
            replay.unlink()
            digests = json.loads((path / DIGESTS).read_text())
            digests.pop(REPLAY, None)
            tmp = path / f"{DIGESTS}.tmp"
            tmp.write_text(json.dumps(digests))
            os.replace(tmp, path / DIGESTS)
