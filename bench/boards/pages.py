"""A board's files: ``README.md`` and ``index.html`` (tables, sortable columns, the sweep and claim charts as SVG)."""

from __future__ import annotations

import html
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from bench import safefs
from bench.boards import aggregates, extensions, schema
from bench.boards.schema import DEFAULT_BY, SHOW_SAMPLE, Entry, board_dir, ranked
from bench.boards.tables import (
    NO_VERIFIED,
    SWEEP_NOTE,
    TRUSTED_NOTE,
    Board,
    BoardRow,
    board,
    board_extra,
    check_metric,
    curves_of,
    domains_not_run,
    floor_line,
    markdown,
    old_verdicts,
    parse_metric,
    steps_text,
    sweep_rows,
)
from bench.boards.verification import verify
from bench.results import analysis, breaking, claims, sweep_report
from bench.results.reference import floor_level

_PALETTE = ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860")  # the board's SVG colours


def _svg_open(width: int, height: int, label: str, y: Callable[[float], float], lo: float, hi: float) -> list[str]:
    """An inline SVG's opening tag (``label`` as its accessible name) and its y axis's two end labels."""
    return [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" role="img" '
        f'aria-label="{html.escape(label)}">',
        f'<text x="4" y="{y(hi) + 4:.1f}" font-size="10">{hi:.0f}</text>',
        f'<text x="4" y="{y(lo):.1f}" font-size="10">{lo:.0f}</text>',
    ]


def _curve(
    k: int, name: str, xs: list[float], ys: list[float], band: tuple[list[float], list[float]], width: int
) -> list[str]:
    """An SVG chart's ``k``-th curve, in pixels: its 95% band (``(low, high)`` under ``xs``), its line with ``name``
    as its title, and its legend entry at the right, in the board's ``k``-th colour."""
    colour = _PALETTE[k % len(_PALETTE)]
    low, high = band
    outline = list(zip(xs, high, strict=True)) + list(zip(xs[::-1], low[::-1], strict=True))
    line = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(xs, ys, strict=True))
    return [
        f'<polygon points="{" ".join(f"{a:.1f},{b:.1f}" for a, b in outline)}" fill="{colour}" fill-opacity="0.15"/>',
        f'<polyline points="{line}" fill="none" stroke="{colour}" stroke-width="1.5"><title>{html.escape(name)}'
        "</title></polyline>",
        f'<text x="{width - 84}" y="{21 + 14 * k}" font-size="11" fill="{colour}">{html.escape(name)}</text>',
    ]


def _sweep_svg(domain: str, param: str, by_entry: dict[str, Any]) -> str:
    """One 1-D sweep: mean return against the factor per entry, with its 95% CI band, inline SVG; the domain's
    floor too where an entry's breaking line is under it (:func:`bench.results.breaking.under_floor`)."""

    points = [p for curve in by_entry.values() for p in curve["points"]]
    if not points:
        return ""
    x_lo, x_hi = min(p["factor"] for p in points), max(p["factor"] for p in points)
    y_lo, y_hi = min(p["ci_low"] for p in points), max(p["ci_high"] for p in points)
    floor = breaking.floor_under(by_entry.values())  # drawn where a line is under it, as the report's figure does
    level = None if floor is None else floor_level(floor)
    if level is not None:
        y_lo, y_hi = min(y_lo, level), max(y_hi, level)
    if x_hi == x_lo or y_hi == y_lo:
        return ""
    width, height, left, bottom = 420, 240, 56, 34

    def x(v: float) -> float:
        return left + (v - x_lo) / (x_hi - x_lo) * (width - left - 90)

    def y(v: float) -> float:
        return 10 + (y_hi - v) / (y_hi - y_lo) * (height - bottom - 10)

    parts = [
        *_svg_open(width, height, f"{domain}: sweep over {param}", y, y_lo, y_hi),
        f'<text x="{x(x_lo):.1f}" y="{height - 18}" font-size="10">{x_lo:g}</text>',
        f'<text x="{x(x_hi) - 10:.1f}" y="{height - 18}" font-size="10">{x_hi:g}</text>',
        f'<text x="{left}" y="{height - 4}" font-size="11">{html.escape(param)} (factor of nominal)</text>',
    ]
    if x_lo < 1.0 < x_hi:
        parts.append(f'<line x1="{x(1.0):.1f}" x2="{x(1.0):.1f}" y1="10" y2="{height - bottom}" stroke="#bbb"/>')
    if level is not None:
        parts.append(
            f'<line x1="{left}" x2="{width - 90}" y1="{y(level):.1f}" y2="{y(level):.1f}" stroke="#444" '
            f'stroke-dasharray="6 3 1 3"><title>floor: a trivial policy ({level:.0f}) {breaking.UNDER_FLOOR_MARK}'
            "</title></line>"
            f'<text x="{width - 84}" y="{y(level) + 4:.1f}" font-size="10" fill="#444">floor '
            f"{breaking.UNDER_FLOOR_MARK}</text>"
        )
    for k, (name, curve) in enumerate(by_entry.items()):
        pts = curve["points"]
        xs = [x(p["factor"]) for p in pts]
        band = ([y(p["ci_low"]) for p in pts], [y(p["ci_high"]) for p in pts])
        parts += _curve(k, name, xs, [y(p["mean"]) for p in pts], band, width)
    parts.append("</svg>")
    return "".join(parts)


def _profile_svg(split: str, profile: dict[str, Any]) -> str:
    """One split's performance profiles across domains: per agent the fraction of seeds above each fraction of the
    achievable return, with its 95% band, inline SVG (:func:`bench.boards.aggregates.profiles`)."""
    curves = {a: splits[split] for a, splits in profile["agents"].items() if split in splits}
    if not curves:
        return ""
    taus = aggregates.TAUS
    width, height, left, bottom = 420, 240, 56, 34

    def x(v: float) -> float:
        return left + (v - taus[0]) / (taus[-1] - taus[0]) * (width - left - 90)

    def y(v: float) -> float:
        return 10 + (1.0 - v) * (height - bottom - 10)

    parts = [*_svg_open(width, height, f"performance profiles across domains, {split} split", y, 0.0, 1.0)]
    for tick in (0.0, 0.25, 0.5, 0.75, 1.0):
        parts.append(f'<text x="{x(tick) - 8:.1f}" y="{height - 18}" font-size="10">{tick:g}</text>')
        parts.append(f'<line x1="{x(tick):.1f}" x2="{x(tick):.1f}" y1="10" y2="{height - bottom}" stroke="#eee"/>')
    parts.append(
        f'<text x="{left}" y="{height - 4}" font-size="11">{html.escape(split)}: share of seeds above tau of the '
        "achievable return</text>"
    )
    for k, (agent, (estimate, low, high)) in enumerate(curves.items()):
        band = ([y(v) for v in low], [y(v) for v in high])
        parts += _curve(k, agent, [x(t) for t in taus], [y(v) for v in estimate], band, width)
    parts.append("</svg>")
    return "".join(parts)


def markdown_html(lines: list[str]) -> str:
    """The plain Markdown the analysis and a 2-D sweep's table write (headings, paragraphs with ``**bold**``, pipe
    tables) as HTML, every text escaped: the page shows what the README shows."""
    out, table = [], []

    def inline(text: str) -> str:
        parts = html.escape(text).split("**")
        return "".join(f"<b>{p}</b>" if i % 2 else p for i, p in enumerate(parts))

    def flush() -> None:
        if table:
            rows = [row for row in table if not row.startswith("|---")]
            head, *body = [[c.strip() for c in row.strip("|").split("|")] for row in rows]
            out.append("<table><tr>" + "".join(f"<th>{inline(c)}</th>" for c in head) + "</tr>")
            out.extend("<tr>" + "".join(f"<td>{inline(c)}</td>" for c in row) + "</tr>" for row in body)
            out.append("</table>")
            table.clear()

    for line in lines:
        if line.startswith("|"):
            table.append(line)
            continue
        flush()
        if line.startswith(("### ", "#### ")):  # a section's own heading, under the page's domain headings
            out.append(f"<h3>{inline(line.lstrip('#').lstrip())}</h3>")
        elif line.startswith("## "):  # a section of the page's own (the aggregates across domains)
            out.append(f"<h2>{inline(line[3:])}</h2>")
        elif line:
            out.append(f"<p>{inline(line)}</p>")
    flush()
    return "".join(out)


def _points_svg(entries: list[tuple[str, Entry]], domain: str, splits: Sequence[str]) -> str:
    """Per entry and split, every seed's score as a dot and the IQM with its 95% CI as a bar, inline SVG."""
    colours = [_PALETTE[k % len(_PALETTE)] for k in range(len(splits))]
    shown = []
    for name, e in entries:
        per_seed, cells, _ = ranked(e)
        shown.append((name, [(per_seed.get(domain, {}).get(s, {}), cells.get(domain, {}).get(s)) for s in splits]))
    values = [v for _, cs in shown for seeds, _ in cs for v in seeds.values()]
    values += [x for _, cs in shown for _, c in cs if c is not None for x in (c.ci_low, c.ci_high)]
    if not values:
        return ""
    lo, hi = min(values), max(values)
    pad = 0.05 * ((hi - lo) or 1.0)
    lo, hi = lo - pad, hi + pad
    step = 30 * len(splits) + 20
    width, height, left, bottom = max(320, step * len(shown) + 140), 240, 56, 30

    def y(v: float) -> float:
        return 10 + (hi - v) / (hi - lo) * (height - bottom - 10)

    parts = _svg_open(width, height, f"{domain}: per-seed scores", y, lo, hi)
    if lo < 0 < hi:
        parts.append(f'<line x1="{left}" x2="{width}" y1="{y(0):.1f}" y2="{y(0):.1f}" stroke="#bbb"/>')
    for k, (name, cs) in enumerate(shown):
        x0 = left + 10 + k * step
        for j, (seeds, c) in enumerate(cs):
            x = x0 + j * 30
            for n, (seed, v) in enumerate(sorted(seeds.items(), key=lambda item: int(item[0]))):
                jitter = ((n * 7) % 11 - 5) * 1.2  # a fixed spread, so equal scores stay visible
                parts.append(
                    f'<circle cx="{x + 10 + jitter:.1f}" cy="{y(v):.1f}" r="2.5" fill="{colours[j]}" '
                    f'fill-opacity="0.6"><title>{html.escape(name)} {splits[j]} seed {seed}: {v:.2f}</title></circle>'
                )
            if c is not None:
                parts.append(
                    f'<line x1="{x + 22}" x2="{x + 22}" y1="{y(c.ci_high):.1f}" y2="{y(c.ci_low):.1f}" '
                    f'stroke="#000"><title>{html.escape(name)} {splits[j]}: IQM {c.iqm:.2f} '
                    f"[{c.ci_low:.2f}, {c.ci_high:.2f}]</title></line>"
                    f'<line x1="{x + 18}" x2="{x + 26}" y1="{y(c.iqm):.1f}" y2="{y(c.iqm):.1f}" stroke="#000" '
                    'stroke-width="2"/>'
                )
        parts.append(f'<text x="{x0}" y="{height - 10}" font-size="11">{html.escape(name)}</text>')
    for j, split in enumerate(splits):  # the legend
        parts.append(
            f'<circle cx="{width - 75}" cy="{17 + 14 * j}" r="4" fill="{colours[j]}"/>'
            f'<text x="{width - 66}" y="{21 + 14 * j}" font-size="11">{split}</text>'
        )
    parts.append("</svg>")
    return "".join(parts)


SORT_SCRIPT = """
for (const table of document.querySelectorAll("table.board")) {
  table.querySelectorAll("th").forEach((th, col) => th.addEventListener("click", () => {
    const body = table.tBodies[0];
    const asc = th.dataset.order !== "asc";
    table.querySelectorAll("th").forEach(h => delete h.dataset.order);
    th.dataset.order = asc ? "asc" : "desc";
    const rows = Array.from(body.rows);
    const value = r => { const v = r.cells[col].dataset.value; return v === undefined ? r.cells[col].textContent : v; };
    rows.sort((a, b) => {
      const x = value(a), y = value(b), nx = parseFloat(x), ny = parseFloat(y);
      const c = (!isNaN(nx) && !isNaN(ny)) ? nx - ny : String(x).localeCompare(String(y));
      return asc ? c : -c;
    });
    rows.forEach(r => body.appendChild(r));
  }));
}
"""
CLAIM_RULES = (
    "How a verdict is reached (the project's reading of the paper, docs/fidelity.md): paired bootstrap over "
    "seed indices, 95% intervals; a gap comparison supports the claim when its interval lies above 0, CLAC's own "
    f"split / train when it lies above {claims.RETAINED}, claim 3's ratio when it lies inside "
    f"[{claims.SIMILAR[0]}, {claims.SIMILAR[1]}]; wholly on the other side contradicts, straddling is "
    "inconclusive; a claim is supported when every comparison is, contradicted when any is. A comparison "
    "leaning on an agent whose train-split mean does not beat, with 95% confidence, the better of doing nothing "
    "and uniform random actions on that split is not judged (the agent did not learn the task)."
)


def page(view: Board) -> str:
    """The board as a self-contained HTML page: sortable tables (click a header) and bar charts, no network."""

    suite, by = view.suite, view.by
    out = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>capbench leaderboard: {html.escape(suite)}</title>",
        "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse;margin:1em 0}"
        "th,td{border:1px solid #ccc;padding:4px 8px;text-align:right}th{cursor:pointer;background:#f3f3f3}"
        "td:nth-child(2),td:nth-child(3){text-align:left}th[data-order=asc]::after{content:' \\25B2'}"
        "th[data-order=desc]::after{content:' \\25BC'}</style></head><body>",
        f"<h1>capbench leaderboard: {html.escape(suite)}</h1>",
        f"<p>Ranked by {html.escape(by)}; click a column header to sort. Intervals are 95% bootstrap CIs over "
        "seeds, printed to the leading digit of their Monte-Carlo error. Charts: each seed's score as a dot, per "
        "split, with the IQM and its 95% CI as a bar (a bimodal result shows as two clusters).</p>",
    ]
    if not view.entries:
        out.append("<p>No entries yet.</p>")
    for domain, rows in view.tables.items():
        out += _domain_html(view, domain, rows)
    for domain in view.not_run:
        out.append(
            f"<h2>{html.escape(domain)}</h2><p>Not run: no entry has results for this domain of the suite yet.</p>"
        )
    for found in view.aggregates:
        out.append(markdown_html(aggregates.markdown(found)))
        if (profile := found.get("profiles")) is not None:
            out.append("".join(_profile_svg(split, profile) for split in aggregates.SPLITS))
    plans = dict(view.plan)
    for group, found in view.found_claims:
        out += _claims_html(group, found, plans.get(group))
    if view.unverified:
        out.append(
            "<h2>Unverified entries</h2><p>No policies to re-run: their per-seed numbers are taken on trust; "
            "they are ranked in a table of their own under each domain's verified entries and take no part in "
            "the paper's claims.</p><ul>"
        )
        out += [f"<li>{html.escape(n)}: {html.escape(why)}</li>" for n, why in view.unverified]
        out.append("</ul>")
    if view.left_out:
        out.append("<h2>Entries left out</h2><p>These entries do not verify and are not ranked:</p><ul>")
        out += [f"<li>{html.escape(n)}: {html.escape(problems)}</li>" for n, problems in view.left_out]
        out.append("</ul>")
    out.append(f"<script>{SORT_SCRIPT}</script></body></html>")
    return "\n".join(out)


def _table_html(view: Board, domain: str, rows: tuple[BoardRow, ...], suffix: str) -> list[str]:
    """One of a domain's sortable ranked tables (its id ``board-<domain><suffix>``)."""
    out = [
        f"<table class='board' id='board-{html.escape(domain)}{suffix}'><thead><tr>"
        "<th>rank</th><th>entry</th><th>agent</th><th>seeds</th>"
        + "".join(f"<th>{s} {m}</th>" for s, m in view.columns[domain])
        + "<th>budget</th><th>trainer</th><th>checked</th></tr></thead><tbody>"
    ]
    for row in rows:
        cells = [
            f"<td>{row.rank}</td>",
            f"<td title='{html.escape(row.machine)}'>{html.escape(row.name)}</td>",
            f"<td>{html.escape(row.agent)}</td>",
            f"<td>{row.seeds}</td>",
        ]
        for v, ci in zip(row.values, row.intervals, strict=True):
            shown = "n/a" if v is None else f"{v:.2f}<small>{html.escape(ci)}</small>"
            cells.append(f"<td data-value='{'' if v is None else repr(v)}'>{shown}</td>")
        cells += [
            f"<td data-value='{row.budget}'>{steps_text(row.budget)}</td>",
            f"<td>{row.trainer}, {row.precision}</td>",
            f"<td>{html.escape(row.checked)}</td>",
        ]
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</tbody></table>")
    return out


def _domain_html(view: Board, domain: str, rows: tuple[BoardRow, ...]) -> list[str]:
    """One domain's part of the page: its ranked table, the seeds' scores as dots, its sweeps and retention."""
    out = [f"<h2>{html.escape(domain)}</h2>"]
    out += _table_html(view, domain, rows, "") if rows else [f"<p>{html.escape(NO_VERIFIED)}</p>"]
    if trusted := view.trusted.get(domain, ()):
        out.append(f"<p>{html.escape(TRUSTED_NOTE)}</p>")
        out += _table_html(view, domain, trusted, "-trusted")
    if domain in view.floors:
        out.append(f"<p>{html.escape(floor_line(view.floors[domain]))}</p>")
    out.append("<p><small>Hover an entry's name for where it ran.</small></p>")
    splits = [split for split, stat in view.columns[domain] if stat == "iqm"]
    out.append(_points_svg([(row.name, view.entries[row.name]) for row in view.rows(domain)], domain, splits))
    for param, by_entry in sorted(view.sweeps.get(domain, {}).items()):
        out.append(f"<h3>{html.escape(domain)}: sweep over {html.escape(param)}</h3>")
        out.append(_sweep_svg(domain, param, by_entry))
    for name, grid in view.grids.get(domain, ()):  # a 2-D sweep: its table of mean returns, the contour marked
        table = sweep_report.grid_table(domain, name, grid)
        out.append(markdown_html(table))
    if rows_swept := sweep_rows(swept := view.sweeps.get(domain, {})):
        out.append(
            f"<p>{html.escape(SWEEP_NOTE)}.</p><table><tr><th>entry</th><th>parameter</th><th>swept</th>"
            "<th>breaks below 1</th><th>breaks above 1</th></tr>"
            + "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows_swept)
            + "</table>"
            + "".join(f"<p>{html.escape(t)}</p>" for t in sweep_report.under_floor_lines(curves_of(swept)) if t)
        )
    for label, _, header, kept in (r for r in view.retention if r[1] == domain):
        title = sweep_report.kept_title(html.escape(domain), html.escape(header[2]), f" (entries {html.escape(label)})")
        out.append(
            f"<h3>{title}</h3><p>{html.escape(sweep_report.kept_note(header[2]))}</p><table><tr>"
            + "".join(f"<th>{html.escape(h)}</th>" for h in header)
            + "</tr>"
            + "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in kept)
            + "</table>"
            + "".join(f"<p>{html.escape(t)}</p>" for t in sweep_report.kept_under_floor_lines(kept) if t)
        )
    return out


def _claims_html(group: str, found: list[dict[str, Any]], plan: Any) -> list[str]:
    """The paper's claims of one group of entries: each claim's comparisons, the engines side by side, the rules,
    and the analysis plan's verdicts (``plan``, where the group has them)."""
    out: list[str] = []
    out.append(f"<h2>The paper's claims, computed as the paper states them (entries {html.escape(group)})</h2>")
    out.append(f"<p>{html.escape(claims.INTERVAL_NOTE)} (docs/fidelity.md).</p>")
    for claim in found:
        out.append(
            f"<h3>Claim {claim['claim']}, {html.escape(claim['domain'])} ({claim['mode']}): {claim['verdict']}</h3>"
            f"<p>{html.escape(claim['statement'])}</p><table><tr><th>quantity</th><th>versus</th>"
            "<th>estimate [95% CI]</th><th>seeds</th><th>verdict</th></tr>"
        )
        for c in claim["comparisons"]:
            value = "n/a" if c["estimate"] is None else html.escape(claims.estimate_text(claim, c))
            out.append(
                f"<tr><td>{html.escape(c['quantity'])}</td><td>{html.escape(c['versus'])}</td><td>{value}</td>"
                f"<td>{c['n_seeds']}</td><td>{html.escape(claims.verdict_text(c))}</td></tr>"
            )
        out.append("</table>")
        out += [f"<p>{html.escape(note)}</p>" for note in claim.get("notes", [])]
    for side_by_side in claims.across_engines(found):
        engines = side_by_side["engines"]
        out.append(
            f"<h3>Claim {side_by_side['claim']}, {html.escape(side_by_side['task'])} ({side_by_side['mode']}) "
            f"across engines</h3><p>{html.escape(side_by_side['summary'])}.</p><table class='engines'><tr>"
            "<th>quantity</th><th>versus</th>" + "".join(f"<th>{html.escape(e)}</th>" for e in engines) + "</tr>"
        )
        for row in side_by_side["rows"]:
            texts = [claims.cell_text(row["by_engine"].get(e), side_by_side["claim"]) for e in engines]
            cells = "".join(f"<td>{html.escape(text)}</td>" for text in texts)
            out.append(f"<tr><td>{html.escape(row['quantity'])}</td><td>{html.escape(row['versus'])}</td>{cells}</tr>")
        out.append("</table>")
    out.append(f"<p>{html.escape(CLAIM_RULES)}</p>")
    if plan is not None:
        out.append(markdown_html(analysis.markdown(plan, old_verdicts(found))))
    return out


def render(
    root: Path, suite: str, by: str = DEFAULT_BY, write: bool = True, sample: int | None = SHOW_SAMPLE
) -> tuple[dict[str, Entry], Path, Path, dict[str, list[str]], dict[str, tuple[str, list[str]]]]:
    """Write the board's README.md and index.html from the entries that verify (unless ``write`` is False).

    Returns those entries as the board shows them (an entry and its extensions as one), the two paths,
    ``{entry: [problems]}`` for each entry left out (an entry that fails the data checks, or whose policies do
    not give its numbers on ``sample`` re-run draws per (domain, mode, split), is never ranked, so it cannot
    push the others around), and the entries kept with a few episodes that came out differently on this CPU
    kind (:attr:`Verification.differed`).
    """
    parse_metric(by)
    checked = verify(root, suite, sample)
    entries, left_out = checked.entries, checked.problems
    check_metric(by, entries)
    official = schema.official_resolved(suite)
    folder = board_dir(root, suite)
    readme, index = folder / "README.md", folder / "index.html"
    shown = extensions.pooled(entries)  # an entry and its extensions (more seeds of it) as one
    if write:
        extra = board_extra(suite, shown, entries)
        view = board(suite, shown, by, left_out, not_run=domains_not_run(official, shown), **extra)
        safefs.write_text(readme, markdown(view))
        safefs.write_text(index, page(view))
    return shown, readme, index, left_out, checked.differed
