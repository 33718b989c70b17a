"""What the unit a worker is running is doing, between its results: training steps, evaluation episodes.

A worker runs one unit at a time. While it trains or evaluates, a :class:`Reporter` for that stage is
current (:func:`stage`); the loops report to it (:func:`at`, :func:`advance`), which costs nothing when
no stage is open (``bench leaderboard verify``'s and the tests' own calls). The reporter

- writes ``<run>/progress/<unit>.json`` at most every ``WRITE_EVERY_S`` seconds (atomically), which the
  driver reads to draw a live line per running unit on a terminal (:func:`read`, :func:`describe`); the
  file goes when the stage ends, and a run directory's ``progress/`` is never data of the run;
- prints a plain line to the worker's stderr at most every ``LOG_EVERY_S`` seconds when that is a log
  file, not a terminal (a background run's sign of life inside a unit that can take hours).
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench import safefs

FOLDER = "progress"
WRITE_EVERY_S = 2.0
#: how often a worker logging to a file says where it is (``CAPBENCH_LOG_EVERY_S`` sets it; 0: at every report)
LOG_EVERY_S = float(os.environ.get("CAPBENCH_LOG_EVERY_S", "60"))


def log(unit_id: str, message: str) -> None:
    """A line on the worker's stderr when it is a log file, not a terminal (there the driver draws the
    progress): ``HH:MM:SS <unit>: <message>``."""
    if not sys.stderr.isatty():
        print(f"{time.strftime('%H:%M:%S')} {unit_id}: {message}", file=sys.stderr, flush=True)


@dataclass
class Reporter:
    """One stage of one unit: ``done`` of ``total`` ``what`` (steps, episodes) since ``started``."""

    run_dir: Path | None
    unit_id: str
    phase: str
    total: int
    what: str
    done: int = 0
    base: int = 0  # what was done before this stage began (a resumed unit's earlier chunks)
    started: float = field(default_factory=time.monotonic)
    written: float = 0.0
    logged: float = field(default_factory=time.monotonic)

    def at(self, done: int) -> None:
        self.done = min(int(done), self.total)
        now = time.monotonic()
        if self.run_dir is not None and now - self.written >= WRITE_EVERY_S:
            self.written = now
            self._write()
        if now - self.logged >= LOG_EVERY_S:
            self.logged = now
            log(self.unit_id, describe(self.snapshot()))

    def snapshot(self) -> dict[str, Any]:
        seconds = time.monotonic() - self.started
        return {
            "unit": self.unit_id,
            "phase": self.phase,
            "done": self.done,
            "total": self.total,
            "what": self.what,
            "rate": (self.done - self.base) / seconds if seconds > 0 else 0.0,
        }

    def _write(self) -> None:
        assert self.run_dir is not None
        folder = self.run_dir / FOLDER
        try:
            folder.mkdir(exist_ok=True)
            safefs.write_text(folder / f"{self.unit_id}.json", json.dumps(self.snapshot()))
        except (OSError, safefs.UnsafePath):  # progress is a courtesy: a full disk or a link must not fail the unit
            pass


_current: list[Reporter | None] = [None]


@contextlib.contextmanager
def stage(run_dir: Path | None, unit_id: str, phase: str, total: int, what: str, done: int = 0) -> Iterator[Reporter]:
    """Make a reporter for ``phase`` current for the block; its progress file goes when the block ends."""
    reporter = Reporter(run_dir, unit_id, phase, max(int(total), 1), what, done=int(done), base=int(done))
    _current[0] = reporter
    try:
        yield reporter
    finally:
        _current[0] = None
        if run_dir is not None:
            (run_dir / FOLDER / f"{unit_id}.json").unlink(missing_ok=True)
            with contextlib.suppress(OSError):  # the last unit's stage leaves no folder behind
                (run_dir / FOLDER).rmdir()


def at(done: int) -> None:
    """The current stage has done ``done`` of its total (nothing when no stage is open)."""
    if (reporter := _current[0]) is not None:
        reporter.at(done)


def advance(n: int = 1) -> None:
    """The current stage has done ``n`` more (nothing when no stage is open)."""
    if (reporter := _current[0]) is not None:
        reporter.at(reporter.done + n)


def clear(run_dir: Path) -> None:
    """Remove what workers of an earlier, killed driver left (the driver that holds the run's lock calls it)."""
    for path in (Path(run_dir) / FOLDER).glob("*.json"):
        path.unlink(missing_ok=True)


def read(run_dir: Path) -> dict[str, dict[str, Any]]:
    """Every running unit's last snapshot, ``{unit: snapshot}`` (a file that is half written or gone is skipped)."""
    found = {}
    for path in sorted((Path(run_dir) / FOLDER).glob("*.json")):
        try:
            snapshot = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(snapshot, dict) and {"unit", "phase", "done", "total", "what", "rate"} <= set(snapshot):
            found[str(snapshot["unit"])] = snapshot
    return found


def time_left(snapshot: dict[str, Any]) -> str | None:
    """``4 min`` (``45 s`` under a minute and a half) at the snapshot's rate; ``None`` before it has one."""
    rate = float(snapshot["rate"])
    if rate <= 0:
        return None
    left = (int(snapshot["total"]) - int(snapshot["done"])) / rate
    return f"{left / 60:.0f} min" if left >= 90 else f"{left:.0f} s"


def describe(snapshot: dict[str, Any]) -> str:
    """``evaluating: 120/600 episodes, 2.1/s, about 4 min left``."""
    text = f"{snapshot['phase']}: {int(snapshot['done']):,}/{int(snapshot['total']):,} {snapshot['what']}"
    if (left := time_left(snapshot)) is not None:
        text += f", {float(snapshot['rate']):.1f}/s, about {left} left"
    return text
