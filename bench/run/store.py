"""The results store: one SQLite file per run directory, written by the driver only.

Tables: ``runs`` (the resolved suite and versions), ``jobs`` (status, timings, traceback of a
failure), ``curves`` (every training episode), ``episodes`` (every evaluation episode with the
factors applied and the physics read back), ``failed_episodes`` (evaluation episodes whose
action or return was not finite, with the reason; never scored), ``notes`` (what a worker
reported, such as a damaged checkpoint set aside), and ``sweeps`` / ``sweep_episodes`` (``bench
sweep``'s requests and episodes: a point's episodes by job, mode, point and index, a failed one with
its error and no return). WAL journaling; each finished job lands in
one transaction, so a crash loses at most the job in flight, never a stored one.

Every SQLite error is raised as :class:`StoreError` (a ``ValueError``) naming the file and what
to do, so a damaged store never ends a command in a traceback.
"""

from __future__ import annotations

import functools
import json
import math
import sqlite3
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")

SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    run_hash TEXT PRIMARY KEY, suite TEXT NOT NULL, description TEXT, scale REAL NOT NULL,
    resolved TEXT NOT NULL, versions TEXT NOT NULL, created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS jobs (
    job_id TEXT PRIMARY KEY, domain TEXT NOT NULL, agent TEXT NOT NULL, seed INTEGER NOT NULL,
    config TEXT NOT NULL, status TEXT NOT NULL DEFAULT 'pending', steps INTEGER, wall_s REAL,
    error TEXT, finished REAL
);
CREATE TABLE IF NOT EXISTS curves (
    job_id TEXT NOT NULL, timestep INTEGER NOT NULL, episode_return REAL NOT NULL, episode_length INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS episodes (
    job_id TEXT NOT NULL, split TEXT NOT NULL, idx INTEGER NOT NULL, episode_return REAL NOT NULL,
    length INTEGER NOT NULL, params TEXT NOT NULL, physics TEXT NOT NULL, trace TEXT,
    mode TEXT NOT NULL DEFAULT 'deterministic', PRIMARY KEY (job_id, split, idx, mode)
);
CREATE TABLE IF NOT EXISTS failed_episodes (
    job_id TEXT NOT NULL, split TEXT NOT NULL, idx INTEGER NOT NULL, length INTEGER NOT NULL,
    reason TEXT NOT NULL, params TEXT NOT NULL, physics TEXT NOT NULL,
    mode TEXT NOT NULL DEFAULT 'deterministic', PRIMARY KEY (job_id, split, idx, mode)
);
CREATE TABLE IF NOT EXISTS notes (job_id TEXT NOT NULL, note TEXT NOT NULL, created REAL NOT NULL);
CREATE TABLE IF NOT EXISTS sweeps (
    request TEXT PRIMARY KEY, created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS sweep_episodes (
    job_id TEXT NOT NULL, mode TEXT NOT NULL, point TEXT NOT NULL, idx INTEGER NOT NULL, episode_return REAL,
    length INTEGER NOT NULL, error TEXT, params TEXT NOT NULL, physics TEXT NOT NULL,
    PRIMARY KEY (job_id, mode, point, idx)
);
CREATE INDEX IF NOT EXISTS curves_job ON curves (job_id);
"""


DAMAGED = "the store was edited or damaged: run the suite again into a fresh --out"
_PLAN_KEYS = {"eval_episodes": int, "splits": list, "steps": int, "seeds": int}


def malformed(resolved: Any) -> str:
    """``""`` for a resolved suite with what every reader of a run takes from it, else what it lacks."""
    if not isinstance(resolved, dict):
        return "is not a mapping"
    for key, kind in (("domains", dict), ("agents", dict), ("scale", (int, float))):
        if not isinstance(resolved.get(key), kind):
            return f"has no {key!r}" if key not in resolved else f"has a {key!r} of the wrong type"
    if not resolved["domains"]:
        return "has no domains"
    for domain, plan in resolved["domains"].items():
        if not isinstance(plan, dict):
            return f"has a malformed plan for {domain!r}"
        for key, kind in _PLAN_KEYS.items():
            if not isinstance(plan.get(key), kind):
                return (
                    f"has no {key!r} for {domain!r}" if key not in plan else f"has a malformed {key!r} for {domain!r}"
                )
    return ""


class StoreError(ValueError):
    """The results store cannot be read or written; the message names the file and what to do."""


def _explain(path: Path, err: sqlite3.Error) -> StoreError:
    text = str(err)
    if "full" in text or "unable to open" in text or "readonly" in text or "disk I/O" in text:
        return StoreError(
            f"cannot write the results store {str(path)!r}: {text}. Every job already stored is kept; "
            "free space (or fix the folder's permissions) and rerun the same command to continue."
        )
    return StoreError(
        f"the results store {str(path)!r} is damaged or not a capbench store ({text}). Keep a copy of it, "
        "then move the run directory aside and rerun `bench run` to start the run again; "
        "`sqlite3 results.sqlite .recover` may rescue what it holds."
    )


def _guarded(method: Callable[..., T]) -> Callable[..., T]:
    @functools.wraps(method)
    def wrapper(self: Store, *args: Any, **kwargs: Any) -> T:
        try:
            return method(self, *args, **kwargs)
        except sqlite3.IntegrityError:
            raise  # the data offered, not the store: the caller decides
        except sqlite3.Error as err:
            raise _explain(self.path, err) from None

    return wrapper


def _failure(episode: dict[str, Any]) -> str | None:
    """Why an evaluation episode cannot be scored, or ``None``: its own error, or a return that is not finite."""
    if episode.get("error"):
        return str(episode["error"])
    value = episode.get("return")
    if not isinstance(value, int | float) or not math.isfinite(value):
        return f"the return is {value}"
    return None


class Store:
    """The run directory's ``results.sqlite``."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        try:
            self.db = sqlite3.connect(self.path, timeout=30)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=NORMAL")
            self.db.executescript(SCHEMA)
            self._add_modes()
            self.db.execute("PRAGMA quick_check").fetchall()
        except sqlite3.Error as err:
            raise _explain(self.path, err) from None

    def _add_modes(self) -> None:
        """A store written before evaluation modes: rebuild its episode tables with ``mode`` in the key (every
        episode it holds was deterministic), in one transaction, losing nothing."""
        for table in ("episodes", "failed_episodes"):
            columns = [r[1] for r in self.db.execute(f"PRAGMA table_info({table})")]
            if "mode" in columns:
                continue
            create = SCHEMA[SCHEMA.index(f"CREATE TABLE IF NOT EXISTS {table} (") :].split(";")[0]
            with self.db:
                self.db.execute(f"ALTER TABLE {table} RENAME TO {table}_before_modes")
                self.db.execute(create)
                names = ", ".join(columns)
                self.db.execute(
                    f"INSERT INTO {table} ({names}, mode) SELECT {names}, 'deterministic' FROM {table}_before_modes"
                )
                self.db.execute(f"DROP TABLE {table}_before_modes")

    def close(self) -> None:
        self.db.close()

    # --- the run ------------------------------------------------------------------------------

    @_guarded
    def run_info(self) -> dict[str, Any] | None:
        row = self.db.execute("SELECT run_hash, suite, description, scale, resolved, versions FROM runs").fetchone()
        if row is None:
            return None
        keys = ("run_hash", "suite", "description", "scale", "resolved", "versions")
        info = dict(zip(keys, row, strict=True))
        try:
            info["resolved"], info["versions"] = json.loads(info["resolved"]), json.loads(info["versions"])
        except (TypeError, ValueError) as err:
            raise ValueError(f"{self.path}: the run's protocol is not JSON ({err}); {DAMAGED}") from None
        if why := malformed(info["resolved"]):
            raise ValueError(f"{self.path}: the run's protocol (runs.resolved) {why}; {DAMAGED}")
        return info

    @_guarded
    def init_run(
        self, run_hash: str, suite: str, description: str, scale: float, resolved: dict, versions: dict
    ) -> None:
        with self.db:
            self.db.execute(
                "INSERT OR IGNORE INTO runs VALUES (?, ?, ?, ?, ?, ?, ?)",
                (run_hash, suite, description, scale, json.dumps(resolved), json.dumps(versions), time.time()),
            )

    @_guarded
    def add_jobs(self, jobs: Iterable[Any]) -> None:
        with self.db:
            self.db.executemany(
                "INSERT OR IGNORE INTO jobs (job_id, domain, agent, seed, config) VALUES (?, ?, ?, ?, ?)",
                [(j.job_id, j.domain, j.agent, j.seed, json.dumps(j.to_dict())) for j in jobs],
            )

    # --- jobs ---------------------------------------------------------------------------------

    @_guarded
    def status(self) -> dict[str, str]:
        return dict(self.db.execute("SELECT job_id, status FROM jobs"))

    @_guarded
    def failures(self) -> dict[str, str]:
        return dict(self.db.execute("SELECT job_id, error FROM jobs WHERE status = 'failed'"))

    @_guarded
    def record_result(self, result: dict[str, Any]) -> None:
        """Store a finished job's training curve and evaluation episodes in one transaction."""
        job_id = result["job_id"]
        with self.db:
            self.db.execute("DELETE FROM curves WHERE job_id = ?", (job_id,))
            self.db.execute("DELETE FROM episodes WHERE job_id = ?", (job_id,))
            self.db.execute("DELETE FROM failed_episodes WHERE job_id = ?", (job_id,))
            self.db.executemany(
                "INSERT INTO curves VALUES (?, ?, ?, ?)", [(job_id, t, r, n) for t, r, n in result["curve"]]
            )
            for e in result["episodes"]:
                reason = _failure(e)
                params, physics = json.dumps(e["params"]), json.dumps(e["physics"])
                mode = e.get("mode", "deterministic")
                if reason is None:
                    self.db.execute(
                        "INSERT INTO episodes VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                        (job_id, e["split"], e["idx"], e["return"], e["length"], params, physics, e.get("trace"), mode),
                    )
                else:
                    self.db.execute(
                        "INSERT INTO failed_episodes VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                        (job_id, e["split"], e["idx"], e["length"], reason, params, physics, mode),
                    )
            self.db.executemany(
                "INSERT INTO notes VALUES (?, ?, ?)", [(job_id, n, time.time()) for n in result.get("notes", [])]
            )
            self.db.execute(
                "UPDATE jobs SET status = 'done', steps = ?, wall_s = ?, error = NULL, finished = ? WHERE job_id = ?",
                (result["steps"], result["wall_s"], time.time(), job_id),
            )

    @_guarded
    def record_failure(self, job_id: str, error: str) -> None:
        with self.db:
            self.db.execute(
                "UPDATE jobs SET status = 'failed', error = ?, finished = ? WHERE job_id = ?",
                (error, time.time(), job_id),
            )

    # --- reading ------------------------------------------------------------------------------

    @_guarded
    def jobs(self) -> list[dict[str, Any]]:
        rows = self.db.execute(
            "SELECT job_id, domain, agent, seed, status, steps, wall_s, config FROM jobs ORDER BY job_id"
        )
        keys = ("job_id", "domain", "agent", "seed", "status", "steps", "wall_s", "config")
        return [{**dict(zip(keys, r, strict=True)), "config": json.loads(r[-1])} for r in rows]

    @_guarded
    def episodes(self, mode: str = "deterministic") -> list[dict[str, Any]]:
        """The scored evaluation episodes of one mode (``deterministic`` or ``stochastic``)."""
        rows = self.db.execute(
            "SELECT e.job_id, j.domain, j.agent, j.seed, e.split, e.idx, e.episode_return, e.length, e.params, "
            "e.physics, e.trace FROM episodes e JOIN jobs j USING (job_id) WHERE e.mode = ? "
            "ORDER BY e.job_id, e.split, e.idx",
            (mode,),
        )
        keys = ("job_id", "domain", "agent", "seed", "split", "idx", "return", "length", "params", "physics", "trace")
        out = []
        for r in rows:
            row = dict(zip(keys, r, strict=True))
            row["params"], row["physics"] = json.loads(row["params"]), json.loads(row["physics"])
            out.append(row)
        return out

    @_guarded
    def curves(self) -> list[dict[str, Any]]:
        rows = self.db.execute(
            "SELECT c.job_id, j.domain, j.agent, j.seed, c.timestep, c.episode_return, c.episode_length "
            "FROM curves c JOIN jobs j USING (job_id) ORDER BY c.job_id, c.timestep"
        )
        keys = ("job_id", "domain", "agent", "seed", "timestep", "return", "length")
        return [dict(zip(keys, r, strict=True)) for r in rows]

    @_guarded
    def failed_episodes(self) -> list[dict[str, Any]]:
        rows = self.db.execute(
            "SELECT f.job_id, j.domain, j.agent, j.seed, f.split, f.idx, f.length, f.reason, f.mode "
            "FROM failed_episodes f JOIN jobs j USING (job_id) ORDER BY f.job_id, f.mode, f.split, f.idx"
        )
        keys = ("job_id", "domain", "agent", "seed", "split", "idx", "length", "reason", "mode")
        return [dict(zip(keys, r, strict=True)) for r in rows]

    # --- sweeps -------------------------------------------------------------------------------

    @_guarded
    def add_sweep(self, axes: Any, grid: bool, episodes: int) -> None:
        request = {"axes": {a.param: list(a.factors) for a in axes}, "grid": grid, "episodes": episodes}
        with self.db:
            self.db.execute(
                "INSERT OR IGNORE INTO sweeps VALUES (?, ?)", (json.dumps(request, sort_keys=True), time.time())
            )

    @_guarded
    def sweep_done(self) -> set[tuple[str, str, str, int]]:
        """``(job_id, mode, point, idx)`` of every stored sweep episode (a failed one too: it is not rerun)."""
        return {tuple(r) for r in self.db.execute("SELECT job_id, mode, point, idx FROM sweep_episodes")}

    @_guarded
    def record_sweep(self, rows: list[dict[str, Any]]) -> None:
        """A finished batch's episodes, in one transaction; one already stored is kept (idempotent)."""
        with self.db:
            self.db.executemany(
                "INSERT OR IGNORE INTO sweep_episodes VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [
                    (
                        r["job_id"],
                        r["mode"],
                        r["point"],
                        r["idx"],
                        r["return"],
                        r["length"],
                        r["error"],
                        json.dumps(r["params"]),
                        json.dumps(r["physics"]),
                    )
                    for r in rows
                ],
            )

    @_guarded
    def sweep_count(self) -> int:
        return int(self.db.execute("SELECT COUNT(*) FROM sweep_episodes").fetchone()[0])

    @_guarded
    def sweep_episodes(self) -> list[dict[str, Any]]:
        rows = self.db.execute(
            "SELECT s.job_id, j.domain, j.agent, j.seed, s.mode, s.point, s.idx, s.episode_return, s.length, s.error "
            "FROM sweep_episodes s JOIN jobs j USING (job_id) ORDER BY s.job_id, s.mode, s.point, s.idx"
        )
        keys = ("job_id", "domain", "agent", "seed", "mode", "point", "idx", "return", "length", "error")
        return [dict(zip(keys, r, strict=True)) for r in rows]

    @_guarded
    def notes(self) -> list[dict[str, Any]]:
        rows = self.db.execute("SELECT job_id, note FROM notes ORDER BY created")
        return [{"job_id": j, "note": n} for j, n in rows]


def open_store(run_dir: Path) -> Store:
    """The store of a run directory, which must have one."""
    path = Path(run_dir) / "results.sqlite"
    if not path.is_file():
        raise ValueError(f"{str(run_dir)!r} is not a run directory (no results.sqlite); run `bench run` first")
    return Store(path)
