"""Training curves as TensorBoard event files: ``bench run --log tensorboard``.

Each job (each member of a population) writes ``<run>/tensorboard/<job_id>/`` with SB3's own key names, so
``tensorboard --logdir <run>/tensorboard`` shows a capbench run as it shows an SB3 or rl-zoo3 one:

- ``rollout/ep_rew`` and ``rollout/ep_len``: every training episode's return and length at the timestep it
  ended (the run's stored training curve, point for point);
- ``rollout/ep_rew_mean`` and ``rollout/ep_len_mean``: their means over the last 100 episodes, as SB3's
  ``stats_window_size`` gives them;
- ``train/...``: the agent's own logged quantities (losses, the coefficient; CLAC and MIRL their information
  terms), about :data:`TRAIN_POINTS` times per job.

Logging is not part of a run's identity: it changes no number, and a run started without it may be resumed with
it (its earlier sittings are then absent from the files). A job resumed from a checkpoint purges what an earlier
sitting wrote past that checkpoint (``purge_step``), so a curve never shows the lost steps twice. The writer is
torch's ``SummaryWriter``, which needs the ``tensorboard`` package: ``pip install 'capbench[tensorboard]'``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

LOGGERS = ("tensorboard",)
TRAIN_POINTS = 1000  # train/ quantities written per job, at most (about one per steps // TRAIN_POINTS)
WINDOW = 100  # SB3's stats_window_size: the episodes the *_mean curves average


def check(logs: Sequence[str]) -> tuple[str, ...]:
    """``logs`` checked: each a known logger, and what it needs installed; the tuple the workers get."""
    for name in logs:
        if name not in LOGGERS:
            raise ValueError(f"unknown --log {name!r}; known: {', '.join(LOGGERS)}")
    if "tensorboard" in logs:
        try:
            import tensorboard  # noqa: F401  # torch's SummaryWriter imports it on first use
        except ImportError:
            raise ValueError(
                "--log tensorboard needs the tensorboard package: pip install 'capbench[tensorboard]'"
            ) from None
    return tuple(dict.fromkeys(logs))


class TrainingLog:
    """The event files of one unit's members (nothing is written where ``logs`` has no ``tensorboard``), opened at
    ``timestep`` (0, or the checkpoint a job resumed from: what an earlier sitting wrote after it is purged) with
    the members' ``curves`` so far (for the windowed means)."""

    def __init__(
        self,
        logs: Sequence[str],
        run_dir: Path,
        job_ids: Sequence[str],
        steps: int,
        timestep: int = 0,
        curves: Sequence[Sequence[Sequence[float]]] = (),
    ) -> None:
        self.writers: list[Any] = []
        self.every = max(1, steps // TRAIN_POINTS)
        self.last_train: int | None = None
        self.recent: list[deque[tuple[float, int]]] = [deque(maxlen=WINDOW) for _ in job_ids]
        if "tensorboard" not in logs:
            return
        from torch.utils.tensorboard import SummaryWriter  # imports tensorboard: only when asked for

        for recent, curve in zip(self.recent, curves, strict=False):
            recent.extend((float(r), int(n)) for _, r, n in curve[-WINDOW:])
        purge = timestep + 1 if timestep > 0 else None
        self.writers = [
            SummaryWriter(log_dir=str(run_dir / "tensorboard" / job_id), purge_step=purge) for job_id in job_ids
        ]

    def episode(self, k: int, timestep: int, episode_return: float, length: int) -> None:
        if not self.writers:
            return
        writer, recent = self.writers[k], self.recent[k]
        recent.append((episode_return, length))
        writer.add_scalar("rollout/ep_rew", episode_return, timestep)
        writer.add_scalar("rollout/ep_len", length, timestep)
        writer.add_scalar("rollout/ep_rew_mean", sum(r for r, _ in recent) / len(recent), timestep)
        writer.add_scalar("rollout/ep_len_mean", sum(n for _, n in recent) / len(recent), timestep)

    def wants_train(self, timestep: int) -> bool:
        """Whether the train/ quantities are due at ``timestep`` (at most :data:`TRAIN_POINTS` per job)."""
        return bool(self.writers) and (self.last_train is None or timestep - self.last_train >= self.every)

    def train(self, timestep: int, logs: Sequence[dict[str, float]]) -> None:
        """Each member's ``train/`` quantities of its last update (none before the first update)."""
        if not any(logs):
            return
        self.last_train = timestep
        for writer, values in zip(self.writers, logs, strict=True):
            for key, value in values.items():
                writer.add_scalar(key, value, timestep)

    def flush(self) -> None:
        """After each chunk: what is written is on disk before the checkpoint that follows it."""
        for writer in self.writers:
            writer.flush()

    def close(self) -> None:
        for writer in self.writers:
            writer.close()
        self.writers = []
