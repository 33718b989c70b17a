"""A sweep in ``report.md`` and ``figures/``: its tables (curves, breaking points, what is kept of nominal) and
its figures, from :mod:`bench.results.breaking`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bench.results.breaking import (
    FRACTION,
    UNDER_FLOOR_MARK,
    breaking_mark,
    breaking_text,
    floor_under,
    threshold,
    under_floor_note,
)
from bench.results.reference import floor_level


def markdown(found: dict[str, Any], mode: str = "deterministic") -> list[str]:
    """report.md's "Sweeps" section: each 1-D curve's breaking points per agent, and the 2-D grids listed."""
    if mode not in found:
        return []
    lines = [
        "",
        "## Sweeps" + ("" if mode == "deterministic" else f" ({mode} evaluation)"),
        "",
        "`bench sweep` results: each seed's final policy at each factor (the others nominal), the same episode "
        "seeds at every point. Breaking point: where the mean return across seeds first falls below "
        f"{FRACTION:g} of the agent's nominal return (the sweep's own 1.0 point, the same starts; else its "
        "train-split mean), going down and up from 1.0, with a 95% bootstrap CI over seeds and the episodes' "
        "starts together (and the train draws, where they are the nominal; bands likewise); "
        "`< lo` / `> hi`: not within the swept range. Figures: "
        "`figures/<domain>-sweep-<param>.png` (mean and 95% CI band), `figures/<domain>-sweep-<p>-<q>-<agent>.png`.",
    ]
    for domain, agents in found[mode].items():
        params = sorted({p for cell in agents.values() for p in cell.get("1d", {})})
        if params:
            lines += ["", f"### {domain}: breaking points", "", "| agent | parameter | nominal | below 1 | above 1 |"]
            lines.append("|---|---|---|---|---|")
            for agent, cell in agents.items():
                for param in params:
                    curve = cell.get("1d", {}).get(param)
                    if curve is None or "breaking" not in curve:
                        continue
                    shown = [breaking_text(curve, side) for side in ("below", "above")]
                    lines.append(f"| {agent} | {param} | {curve['nominal']:.1f} | {shown[0]} | {shown[1]} |")
            lines += under_floor_lines(c for cell in agents.values() for c in cell.get("1d", {}).values())
        lines += kept_table(domain, agents, params)
        for agent, cell in agents.items():
            for g in cell.get("2d", {}).values():
                lines += grid_table(domain, agent, g)
    return lines


def grid_values(g: dict[str, Any]) -> tuple[list[float], list[float], np.ndarray]:
    """A 2-D grid's factors of its first and second parameter and its mean returns, ``z[second][first]``."""
    p, q = g["params"]
    xs = sorted({pt["factors"][p] for pt in g["points"]})
    ys = sorted({pt["factors"][q] for pt in g["points"]})
    z = np.full((len(ys), len(xs)), np.nan)
    for pt in g["points"]:
        z[ys.index(pt["factors"][q]), xs.index(pt["factors"][p])] = pt["mean"]
    return xs, ys, z


def grid_line(xs: list[float], ys: list[float], z: np.ndarray) -> float | None:
    """The return a 2-D grid breaks below: :data:`FRACTION` of its own (1.0, 1.0) point, if it has one."""
    if 1.0 not in xs or 1.0 not in ys or not math.isfinite(z[ys.index(1.0), xs.index(1.0)]):
        return None
    return threshold(float(z[ys.index(1.0), xs.index(1.0)]), FRACTION)


def grid_table(domain: str, agent: str, g: dict[str, Any]) -> list[str]:
    """A 2-D grid's mean returns as a table (rows: the second parameter; columns: the first), each cell under
    the breaking line (:func:`grid_line`) marked ``*``: the breaking contour, read off the table."""
    p, q = g["params"]
    xs, ys, z = grid_values(g)
    line = grid_line(xs, ys, z)
    below = "" if line is None else f"; `*`: below {FRACTION:g} of the (1, 1) point's return, {line:.1f}"
    lines = [
        "",
        f"### {domain} / {agent}: {p} x {q} (mean return across seeds{below})",
        "",
        f"| {q} \\ {p} | " + " | ".join(f"{x:g}" for x in xs) + " |",
        "|---" * (len(xs) + 1) + "|",
    ]
    for i, y in enumerate(ys):
        cells = []
        for v in z[i]:
            mark = "*" if line is not None and math.isfinite(v) and v < line else ""
            cells.append("n/a" if not math.isfinite(v) else f"{v:.1f}{mark}")
        lines.append(f"| {y:g} | " + " | ".join(cells) + " |")
    return lines


def under_floor_lines(curves: Iterable[dict[str, Any]]) -> list[str]:
    """The footnote (:func:`under_floor_note`) under a table of one domain's 1-D ``curves``, where any is marked;
    every curve of a domain shares its floor."""
    floor = floor_under(curves)
    return [] if floor is None else ["", f"{under_floor_note(floor)}."]


def kept_rows(agents: dict[str, Any], params: list[str]) -> tuple[list[str], list[list[str]]] | None:
    """At each end of every 1-D range, each agent's retention and, where it has one, its paired difference with
    the reference agent (the ``versus`` of :func:`curves`): ``(header, rows)`` of text cells, None where no curve
    is paired with exactly one reference. The header's third cell is the reference."""
    paired = {
        p["versus"]["agent"]
        for cell in agents.values()
        for curve in cell.get("1d", {}).values()
        for p in curve["points"]
        if "versus" in p
    }
    if len(paired) != 1:
        return None
    (reference,) = paired
    others = [a for a in agents if a != reference]
    header = ["parameter", "factor", reference]
    for a in others:
        header += [a, f"{a} - {reference}"]

    def ratio(v: float, lo: float, hi: float, sign: str = "") -> str:
        return f"{v:{sign}.2f} [{lo:{sign}.2f}, {hi:{sign}.2f}]" if math.isfinite(v) else "n/a"

    rows = []
    for param in params:
        curve = agents.get(reference, {}).get("1d", {}).get(param)
        if curve is None or "kept" not in curve["points"][0]:
            continue
        for end in (0, -1):
            point = curve["points"][end]
            row = [param, f"{point['factor']:g}"]
            row.append(ratio(point["kept"], point["kept_ci_low"], point["kept_ci_high"]) + breaking_mark(curve))
            for a in others:
                their_curve = agents[a].get("1d", {}).get(param, {})
                theirs = their_curve.get("points", [])
                mine = theirs[end] if theirs and theirs[end]["factor"] == point["factor"] else {}
                kept_text = ratio(mine["kept"], mine["kept_ci_low"], mine["kept_ci_high"]) + breaking_mark(their_curve)
                row.append(kept_text if "kept" in mine else "n/a")
                v = mine.get("versus")
                row.append(ratio(v["difference"], v["ci_low"], v["ci_high"], "+") if v else "n/a")
            rows.append(row)
    return header, rows


def kept_note(reference: str) -> str:
    return (
        "Each agent's mean return at the factor over its mean at 1.0 (the same seeds and starts) [95% CI over "
        f"seeds and starts]; `a - {reference}`: the difference of the two agents' ratios, paired by seed and start "
        "(every agent's seed k and start i are the same)."
    )


def kept_title(domain: str, reference: str, whose: str = "") -> str:
    return f"{domain}: kept at the ends of each range, paired against {reference}{whose}"


def kept_lines(domain: str, header: list[str], rows: list[list[str]], whose: str = "") -> list[str]:
    """The markdown table of :func:`kept_rows`' ``(header, rows)``, report.md's and a board's; ``whose`` follows
    the title."""
    return [
        "",
        f"### {kept_title(domain, header[2], whose)}",
        "",
        kept_note(header[2]),
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
        *("| " + " | ".join(row) + " |" for row in rows),
        *kept_under_floor_lines(rows),
    ]


def kept_under_floor_lines(rows: list[list[str]]) -> list[str]:
    """The footnote under a :func:`kept_rows` table where a ratio is marked :data:`UNDER_FLOOR_MARK`."""
    if not any(cell.endswith(UNDER_FLOOR_MARK) for row in rows for cell in row):
        return []
    return [
        "",
        f"{UNDER_FLOOR_MARK} that agent's breaking line is under the floor (the note under the breaking points): "
        "keeping its return may only mean it stayed near a trivial policy's.",
    ]


def kept_table(domain: str, agents: dict[str, Any], params: list[str]) -> list[str]:
    """report.md's table of :func:`kept_rows` (nothing where no curve is paired)."""
    found = kept_rows(agents, params)
    return [] if found is None else kept_lines(domain, *found)


def _edges(values: Sequence[float]) -> np.ndarray:
    """Cell edges around sorted grid values: midway between neighbours, and as far out at both ends."""
    v = np.asarray(values, float)
    if v.size == 1:
        return np.array([v[0] - 0.05, v[0] + 0.05])
    mids = (v[1:] + v[:-1]) / 2
    return np.concatenate([[v[0] - (mids[0] - v[0])], mids, [v[-1] + (v[-1] - mids[-1])]])


def figures(found: dict[str, Any], out_dir: Path, save: Callable[[Any, Any, Path], Path]) -> list[Path]:
    """1-D: return against factor per agent with its 95% CI band, one figure per (domain, parameter);
    2-D: a heatmap of the mean return per agent, each cell's value written on it and the breaking contour
    drawn. In every evaluation mode the sweep has: the deterministic figures as ``<domain>-sweep-...png``,
    the others with the mode after the domain (``<domain>-stochastic-sweep-...png``)."""
    written = []
    for mode, by_domain in found.items():
        for domain, agents in by_domain.items():
            slug = domain.replace("/", "-") + ("" if mode == "deterministic" else f"-{mode}")
            written += _curve_figures(domain, agents, mode, slug, out_dir, save)
            written += _grid_figures(domain, agents, mode, slug, out_dir, save)
    return written


def _curve_figures(
    domain: str, agents: dict[str, Any], mode: str, slug: str, out_dir: Path, save: Callable[[Any, Any, Path], Path]
) -> list[Path]:
    import matplotlib.pyplot as plt

    written = []
    params = sorted({p for cell in agents.values() for p in cell.get("1d", {})})
    for param in params:
        fig, ax = plt.subplots(figsize=(6, 4))
        for agent, cell in agents.items():
            curve = cell.get("1d", {}).get(param)
            if curve is None:
                continue
            x = [p["factor"] for p in curve["points"]]
            (line,) = ax.plot(x, [p["mean"] for p in curve["points"]], marker="o", markersize=3, label=agent)
            ax.fill_between(
                x,
                [p["ci_low"] for p in curve["points"]],
                [p["ci_high"] for p in curve["points"]],
                alpha=0.2,
                color=line.get_color(),
            )
            if "breaking" in curve:  # the line a breaking point crosses, and where it does within the grid
                ax.axhline(
                    threshold(curve["nominal"], curve["fraction"]),
                    color=line.get_color(),
                    linestyle="--",
                    linewidth=0.8,
                )
                for side in ("below", "above"):
                    at = curve["breaking"][side]["factor"]
                    if math.isfinite(at):
                        ax.axvline(at, color=line.get_color(), linestyle=":", linewidth=1.0)
        floor = floor_under(c["1d"][param] for c in agents.values() if param in c.get("1d", {}))
        if floor is not None:  # a line under it (under_floor): show what a trivial policy scores
            ax.axhline(
                floor_level(floor),
                color="#444",
                linestyle="-.",
                linewidth=0.8,
                label="floor: a trivial policy (‡)",
            )
        ax.axvline(1.0, color="#888", linewidth=0.8)
        ax.set_xlabel(f"{param} (factor of nominal)")
        ax.set_ylabel("mean return across seeds (95% CI)")
        ax.set_title(
            f"{domain}: sweep over {param}, {mode} evaluation\n"
            "(dashed: the line each agent breaks below; dotted: where it does)",
            fontsize=10,
        )
        written.append(save(fig, ax, out_dir / f"{slug}-sweep-{param}.png"))
    return written


def _grid_figures(
    domain: str, agents: dict[str, Any], mode: str, slug: str, out_dir: Path, save: Callable[[Any, Any, Path], Path]
) -> list[Path]:
    import matplotlib.pyplot as plt

    written = []
    for agent, cell in agents.items():
        for name, g in cell.get("2d", {}).items():
            p, q = g["params"]
            xs, ys, z = grid_values(g)
            fig, ax = plt.subplots(figsize=(6.5, 5))
            image = ax.pcolormesh(_edges(xs), _edges(ys), z)  # each cell centred on its grid point
            fig.colorbar(image, ax=ax, label="mean return across seeds")
            for i, y in enumerate(ys):
                for j, x in enumerate(xs):
                    if math.isfinite(z[i, j]):  # dark text on the colour map's bright end, light on its dark end
                        colour = "black" if image.norm(z[i, j]) > 0.6 else "white"
                        ax.text(x, y, f"{z[i, j]:.0f}", ha="center", va="center", fontsize=7, color=colour)
            line = grid_line(xs, ys, z)
            if line is not None and len(xs) > 1 and len(ys) > 1 and np.nanmin(z) < line < np.nanmax(z):
                ax.contour(xs, ys, z, levels=[line], colors="red", linewidths=1.2)  # the breaking contour
            ax.set_xticks(xs)
            ax.set_yticks(ys)
            ax.set_xlabel(f"{p} (factor)")
            ax.set_ylabel(f"{q} (factor)")
            contour = "" if line is None else f"\n(red: {FRACTION:g} of the (1, 1) point's return, {line:.0f})"
            ax.set_title(f"{domain} / {agent}: {p} x {q}, {mode}{contour}", fontsize=10)
            written.append(save(fig, ax, out_dir / f"{slug}-sweep-{name.replace(',', '-')}-{agent}.png"))
    return written
