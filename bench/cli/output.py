"""How the ``bench`` commands print."""

from __future__ import annotations

from rich.console import Console


def console(stderr: bool = False) -> Console:
    """A console that prints text as given: names, paths and messages from users are never read as markup."""
    return Console(stderr=stderr, markup=False, highlight=False, emoji=False)
