"""Writing into folders that may come from someone else: a run directory or a board is untrusted input.

A run directory someone sent you, or a checkout of someone's boards, may hold symbolic links
(``report.md -> ~/.bashrc``). capbench never makes links, so a folder it writes into must hold
none (:func:`check_tree` refuses one that does, naming the link and its target), and every file
it writes goes to a new temporary file in the same folder, created without following links,
then renamed over the target (:func:`write_bytes`): a link planted at the target is replaced,
never written through. Names that become path components (suite and board names) must be plain
(:func:`plain_name`).
"""

from __future__ import annotations

import contextlib
import os
import re
from pathlib import Path
from typing import IO

PLAIN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")


class UnsafePath(ValueError):
    """A folder capbench would write into holds a link, or a name would leave its folder."""


def plain_name(kind: str, value: str) -> str:
    """``value`` if it is one plain path component (letters, digits, ``.``, ``_``, ``-``; not ``.``/``..``)."""
    if not isinstance(value, str) or not PLAIN.match(value) or set(value) == {"."}:
        raise UnsafePath(
            f"{kind} {value!r} is not a plain name (letters, digits, '.', '_' or '-', starting with a letter "
            "or digit, at most 64): it becomes a folder or file name"
        )
    return value


def check_tree(root: Path, what: str = "folder") -> None:
    """Refuse a folder that is, or holds, a symbolic link anywhere below it (the folder's own path may be one).

    The message names the first link found, where it points, and what to do.
    """
    root = Path(root)
    if not root.exists():
        return
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        for name in sorted(dirnames + filenames):
            path = Path(dirpath, name)
            if path.is_symlink():
                raise UnsafePath(
                    f"the {what} {str(root)!r} holds a symbolic link, {str(path)!r} -> {os.readlink(path)!r}; "
                    "capbench never makes links and never writes through one: remove it (or copy the folder "
                    "without links, e.g. `cp -rL`), then rerun"
                )


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``path`` atomically without following a link: a temporary file beside it, then a rename over it."""
    path = Path(path)
    if path.parent.is_symlink():
        raise UnsafePath(f"{str(path.parent)!r} is a symbolic link; capbench does not write through links")
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
    except OSError as err:  # a read-only folder, a full disk: name the file the user asked for, not the temporary
        raise OSError(err.errno, err.strerror, str(path)) from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)  # replaces a link at ``path`` itself, never its target
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_text(path: Path, text: str) -> None:
    """:func:`write_bytes` of UTF-8 text."""
    write_bytes(path, text.encode("utf-8"))


def open_no_follow(path: Path, flags: int = os.O_RDWR | os.O_CREAT, mode: str = "r+") -> IO[str]:
    """Open (and create) a file for reading and writing; ``OSError`` (ELOOP) if ``path`` is a link."""
    fd = os.open(path, flags | os.O_NOFOLLOW, 0o644)
    return os.fdopen(fd, mode)
