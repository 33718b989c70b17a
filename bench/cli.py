"""The ``bench`` command line."""

from __future__ import annotations

import json
import sys
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

import domains

app = typer.Typer(
    name="bench",
    help="capbench: generalisation of continuous-control agents under physical-parameter shift.",
    no_args_is_help=True,
    add_completion=False,
)


def _fmt(value: float | list[float]) -> str:
    if isinstance(value, list) and len(value) == 1:
        value = value[0]
    if isinstance(value, list):
        distinct = sorted(set(round(v, 6) for v in value))
        return f"{len(value)} values, {'/'.join(f'{v:g}' for v in distinct[:4])}" + ("..." if len(distinct) > 4 else "")
    return f"{value:g}"


def _intervals(union: list[list[float]]) -> str:
    return " U ".join(f"{lo:g}" if lo == hi else f"[{lo:g}, {hi:g}]" for lo, hi in union)


@app.callback()
def _root() -> None:
    """capbench: generalisation of continuous-control agents under physical-parameter shift."""


@app.command("domains")
def domains_command(
    domain_id: Annotated[str | None, typer.Argument(help="Show only this domain.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print machine-readable JSON.")] = False,
) -> None:
    """Every domain, its parameters (nominal read from the engine, the field it scales) and its splits."""
    ids = [domain_id] if domain_id is not None else domains.list_domains()
    described = {d: domains.describe(d) for d in ids}
    if as_json:
        out = {
            d: {
                "params": {n: {"nominal": p["nominal"], "field": p["field"]} for n, p in desc["params"].items()},
                "splits": desc["splits"],
            }
            for d, desc in described.items()
        }
        typer.echo(json.dumps(out, indent=2))
        return
    console = Console()
    for d, desc in described.items():
        table = Table(title=f"{d}  ({desc['engine']}: {desc['wraps']})", title_justify="left")
        table.add_column("parameter")
        table.add_column("nominal")
        table.add_column("engine field")
        for split in desc["splits"]:
            table.add_column(split)
        for name, p in desc["params"].items():
            table.add_row(
                name,
                _fmt(p["nominal"]),
                p["field"],
                *(_intervals(desc["splits"][s][name]) if name in desc["splits"][s] else "-" for s in desc["splits"]),
            )
        console.print(table)
    console.print("Split values are factors of each engine's nominal (1.0 = as shipped).")


def main() -> None:
    """Entry point of the ``bench`` script: bad input exits 2 with a one-line message naming it.

    Typer itself answers usage errors (unknown option, missing argument) with exit status 2.
    """
    try:
        app()
    except ValueError as err:
        Console(stderr=True).print(f"[bold red]error:[/] {err}", highlight=False, soft_wrap=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
