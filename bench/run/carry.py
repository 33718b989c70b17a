"""A run's finished work as a small folder another machine can resume: ``bench carry RUN DEST``.

A run directory's bulk is its checkpoints: a population's replay buffers and optimiser state, tens
of MB a unit while it trains. They are what lets a killed run continue a unit where it stopped, and
they stay on the machine that trained it. A run that has to move (a sitting on a machine whose disk
is not kept, a cluster node given back, a laptop run finished elsewhere) needs only its finished
jobs, and those live in three places: ``results.sqlite`` (every stored job's curve and episodes),
``suite.toml`` and ``policies/<job>.npz``. :func:`carry` copies exactly those into
``DEST/<suite>-<hash>/``, which is itself a run directory:

- ``bench run`` with ``--out`` at it (or at its parent) skips the finished jobs and trains the rest
  from the start (they have no checkpoints there), giving the scores an uninterrupted run gives
  (each unit starts identically in a fresh process: docs/harness.md, "Runs and resuming");
- ``bench report``, ``bench sweep`` and ``bench submit`` read it like the original.

``bench run`` and ``bench sweep`` (what adds to a store) check a carried copy against its
``carry.json`` first (a damaged or edited copy is refused, exit 2) and then rename that file
``carried.json``: from then on the folder is a run directory, and the file only records where its
first jobs came from.

The store is copied with SQLite's backup API, so a run can be carried while it trains: the copy is
the store as of one moment, with the jobs finished by then. A unit whose members were only partly
stored at that moment is trained again whole on resume (its members' rows are replaced by equal
ones). ``carry.json`` beside them says what was carried: the run, how many jobs were done, the
versions that make the run's identity (install those to resume it: other versions give another run
hash, which ``bench run`` refuses), the carrier's Python and the SHA-256 of each file, so a carried
folder that was damaged or edited on the way is refused when it is carried again or resumed
(:func:`check`).
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import re
import shutil
import sqlite3
import tempfile
import time
from pathlib import Path
from typing import Any

from bench import safefs
from bench.worker import checkpoints, policies

MANIFEST, ADOPTED = "carry.json", "carried.json"
JOB_FILE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*\.npz$")  # policies/<job>.npz: one plain component
STORE, SUITE = "results.sqlite", "suite.toml"


def _sha256(path: Path) -> str:
    """A file's SHA-256; for the store, of its rows (``iterdump``), so that opening it, which switches
    its journal mode in the header, or a ``bench report`` on the copy, does not count as a change."""
    if path.name != STORE:
        return checkpoints.sha256(path)
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        digest = hashlib.sha256()
        for line in db.iterdump():
            digest.update(line.encode("utf-8") + b"\n")
    except sqlite3.Error as err:
        raise ValueError(f"{str(path)!r} is not a readable SQLite store ({err}); carry the run again") from None
    finally:
        db.close()
    return digest.hexdigest()


def _snapshot(source: Path, target: Path) -> None:
    """``source``'s database as of one moment, into a single self-contained file (no -wal beside it)."""
    src = sqlite3.connect(f"file:{source}?mode=ro", uri=True)
    dst = sqlite3.connect(target)
    try:
        src.backup(dst)
        dst.execute("PRAGMA journal_mode=DELETE")  # the copy stands alone: no write-ahead log to carry with it
        dst.execute("VACUUM")
        dst.commit()
    finally:
        src.close()
        dst.close()


def carry(run_dir: Path, dest: Path) -> tuple[Path, dict[str, Any]]:
    """Copy ``run_dir``'s finished work to ``dest/<run_dir's name>/``; return that folder and its ``carry.json``.

    ``run_dir`` may itself be a carried copy (carrying it out of a checkout onto a machine's disk, to
    resume there): it is checked against its ``carry.json`` first. ``dest`` may already hold a carried
    copy of the same run (an earlier carry): it is replaced as a whole once the new copy is complete.
    A copy of another run there is refused.
    """
    run_dir, dest = Path(run_dir).resolve(), Path(dest)
    store_path = run_dir / STORE
    if not store_path.is_file():
        raise ValueError(f"{str(run_dir)!r} is not a run directory (it has no {STORE}); name a runs/<suite>-<hash>")
    safefs.check_tree(run_dir, "run directory")
    if (run_dir / MANIFEST).is_file():
        check(run_dir)
    target = dest / run_dir.name
    if target.resolve() == run_dir:
        raise ValueError(f"{str(dest)!r} is the run's own folder; carry it somewhere else")
    if target.exists():
        safefs.check_tree(target, "carried run")
        existing = _run_hash(target / STORE) if (target / STORE).is_file() else None
        if not (target / MANIFEST).is_file() or existing != _run_hash(store_path):
            raise ValueError(
                f"{str(target)!r} exists and is not a carried copy of this run; remove it or choose another destination"
            )
    dest.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{run_dir.name}.carry-", dir=dest))
    work.chmod(0o755)  # mkdtemp's 0700 would keep the copy from whoever it is carried to
    try:
        try:
            _snapshot(store_path, work / STORE)
        except sqlite3.Error as err:
            raise ValueError(f"cannot read the run's store {str(store_path)!r}: {err}; nothing was carried") from None
        db = sqlite3.connect(work / STORE)
        try:
            info = db.execute("SELECT run_hash, suite, versions FROM runs").fetchone()
            status = dict(db.execute("SELECT job_id, status FROM jobs"))
        finally:
            db.close()
        if info is None:
            raise ValueError(f"{str(store_path)!r} holds no run yet; nothing to carry")
        done = sorted(job for job, state in status.items() if state == "done")
        _copy_policies(run_dir, work, done)
        if (run_dir / SUITE).is_file():
            shutil.copyfile(run_dir / SUITE, work / SUITE)
        files = sorted(p.relative_to(work).as_posix() for p in work.rglob("*") if p.is_file())
        manifest = {
            "run": f"{info[1]}-{info[0]}",
            "run_hash": info[0],
            "carried": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "jobs_done": len(done),
            "jobs": len(status),
            "versions": json.loads(info[2]),
            "python": platform.python_version(),
            "sha256": {name: _sha256(work / name) for name in files},
        }
        safefs.write_text(work / MANIFEST, json.dumps(manifest, indent=1) + "\n")
        if target.exists():
            old = target.with_name(f".{target.name}.old-{os.getpid()}")
            os.replace(target, old)
            os.replace(work, target)
            shutil.rmtree(old)
        else:
            os.replace(work, target)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    return target, manifest


def _copy_policies(run_dir: Path, work: Path, done: list[str]) -> None:
    """The finished jobs' policies copied into the carried copy; a finished job without one refuses the carry."""
    (work / policies.FOLDER).mkdir()
    missing = []
    for job in done:
        source = policies.path_of(run_dir, job)
        if source.is_file():
            shutil.copyfile(source, policies.path_of(work, job))
        else:
            missing.append(job)
    if missing:
        raise ValueError(
            f"{len(missing)} finished job(s) of {str(run_dir)!r} keep no policies (policies/{missing[0]}.npz): "
            "a run from before policies were kept, or of an agent capbench cannot export, cannot be carried "
            "whole; report or submit it where it is"
        )


def _run_hash(store: Path) -> str | None:
    db = sqlite3.connect(f"file:{store}?mode=ro", uri=True)
    try:
        row = db.execute("SELECT run_hash FROM runs").fetchone()
    except sqlite3.Error:
        return None
    finally:
        db.close()
    return row[0] if row else None


def _carried_name(name: object) -> bool:
    """A file a carried copy may hold: its store, its suite, or ``policies/<job>.npz`` (never a path out)."""
    if name in (STORE, SUITE):
        return True
    folder, _, file = name.partition("/") if isinstance(name, str) else ("", "", "")
    return folder == policies.FOLDER and JOB_FILE.match(file) is not None


def check(carried: Path) -> dict[str, Any]:
    """``carried``'s manifest, after checking that every file it lists is there with its digest.

    A policies file it does not list is refused too (a job's policies are what its scores are
    recomputed from); what ``bench report`` writes (``report.md``, ``figures/``) may be added.
    """
    carried = Path(carried)
    path = carried / MANIFEST
    if not path.is_file():
        raise ValueError(f"{str(carried)!r} is not a carried run (no {MANIFEST}); make one with `bench carry RUN DEST`")
    safefs.check_tree(carried, "carried run")
    try:
        manifest = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{str(path)!r} is not JSON ({err}); carry the run again") from None
    listed = manifest.get("sha256") if isinstance(manifest, dict) else None
    if not isinstance(listed, dict) or not all(_carried_name(name) for name in listed):
        raise ValueError(f"{str(path)!r} does not list the carried files as {MANIFEST} does; carry the run again")
    present = sorted(p.relative_to(carried).as_posix() for p in carried.rglob("*") if p.is_file())
    extra = [name for name in present if name not in listed and name.startswith(f"{policies.FOLDER}/")]
    if extra:
        raise ValueError(
            f"{str(carried)!r} holds {extra[0]!r}, which its {MANIFEST} does not list; carry the run again"
        )
    for name, digest in listed.items():
        file = carried / name
        if not file.is_file():
            raise ValueError(f"{str(carried)!r} lacks {name!r}, which its {MANIFEST} lists; carry the run again")
        if _sha256(file) != digest:
            raise ValueError(
                f"{str(file)!r} differs from the file that was carried (its SHA-256 does not match {MANIFEST}); "
                "carry the run again from its machine"
            )
    return manifest


def adopt(run_dir: Path) -> dict[str, Any] | None:
    """Before ``bench run`` resumes ``run_dir``: if it is a carried copy, check it and make it a run directory.

    Returns the manifest of a carried copy (now renamed ``carried.json``), or None for any other folder.
    """
    run_dir = Path(run_dir)
    if not (run_dir / MANIFEST).is_file():
        return None
    manifest = check(run_dir)
    os.replace(run_dir / MANIFEST, run_dir / ADOPTED)
    return manifest
