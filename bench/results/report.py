"""``bench report``: scores, ``report.md`` and the paper's figures from a run directory's store."""

from __future__ import annotations

import csv
import io
import math
import re
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

import domains
from bench import safefs
from bench.plan.job import MODES
from bench.plan.protocol import DomainProtocol, Protocol
from bench.results import breaking, claims, effects, scoring, sweep_report
from bench.run.store import open_store
from domains.splits import union_text

PAPER_SUITES = ("paper", "cross-sim", "dm-control")  # the suites whose reports judge the paper's claims
BINS = 20


def load(run_dir: Path) -> dict[str, Any]:
    store = open_store(run_dir)
    try:
        info = store.run_info()
        if info is None:
            raise ValueError(f"{str(run_dir)!r} has an empty store; run `bench run` first")
        return {
            "info": info,
            "jobs": store.jobs(),
            "episodes": {mode: store.episodes(mode) for mode in MODES},  # every mode, [] where the run has none
            "curves": store.curves(),
            "failed_episodes": store.failed_episodes(),
            "notes": store.notes(),
            "sweep_episodes": store.sweep_episodes(),
        }
    finally:
        store.close()


def unfinished(jobs: list[dict[str, Any]]) -> str | None:
    """What a report must say first when some of the run's jobs are not done (``None`` when all are)."""
    failed = sum(j["status"] == "failed" for j in jobs)
    missing = sum(j["status"] != "done" for j in jobs)
    if not missing:
        return None
    return (
        f"the run is unfinished: {missing} of {len(jobs)} jobs are not done ({failed} failed), so its scores "
        "and claims cover the finished jobs only; rerun the same `bench run` command to finish it"
    )


def job_status(run_dir: Path) -> list[dict[str, Any]]:
    store = open_store(run_dir)
    try:
        return store.jobs()
    finally:
        store.close()


def _binned(curves: list[dict], steps: int, start: int = 0, per_step: bool = False) -> tuple[np.ndarray, dict]:
    """Per seed, episodes ending in each of BINS windows of [start, steps]: mean return or reward per step."""
    edges = np.linspace(start, steps, BINS + 1)
    per_seed: dict[int, np.ndarray] = {}
    by_seed: dict[int, list] = defaultdict(list)
    for c in curves:
        if start < c["timestep"] <= steps:
            by_seed[c["seed"]].append(c)
    for seed, rows in by_seed.items():
        t = np.array([r["timestep"] for r in rows])
        ret = np.array([r["return"] for r in rows])
        length = np.array([r["length"] for r in rows])
        idx = np.clip(np.searchsorted(edges, t, side="left") - 1, 0, BINS - 1)
        values = np.full(BINS, np.nan)
        for b in range(BINS):
            m = idx == b
            if m.any():
                values[b] = ret[m].sum() / length[m].sum() if per_step else ret[m].mean()
        per_seed[seed] = values
    return (edges[:-1] + edges[1:]) / 2, per_seed


def _effects_by_mode(data: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """ "Which parameter hurts" (:func:`bench.results.effects.effects`) for each evaluation mode the run has."""
    return {mode: effects.effects(episodes) for mode, episodes in data["episodes"].items() if episodes}


def sweep_curves(data: dict[str, Any]) -> dict[str, Any]:
    """The run's sweeps scored (:func:`bench.results.breaking.curves`): each curve's nominal its own 1.0 point, else the
    agent's train-split episodes; each agent's retention paired against CLAC's where the run has CLAC; a curve
    whose line is under its domain's floor (:func:`bench.results.breaking.under_floor`) is marked."""

    if not data.get("sweep_episodes"):
        return {}
    nominal: dict[tuple[str, str, str], dict[int, dict[int, float]]] = {}
    for mode, episodes in data["episodes"].items():
        for e in episodes:
            if e["split"] == "train" and e["return"] is not None:
                nominal.setdefault((mode, e["domain"], e["agent"]), {}).setdefault(e["seed"], {})[e["idx"]] = e[
                    "return"
                ]
    floors = claims.floors(data["info"]["resolved"], sorted({e["domain"] for e in data["sweep_episodes"]}))
    return breaking.curves(data["sweep_episodes"], nominal, reference=claims.REFERENCE, floors=floors)


def figures(data: dict[str, Any], run_dir: Path, swept: dict[str, Any] | None = None) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    info = data["info"]
    resolved = info["resolved"]
    budget_note = "" if info["scale"] == 1.0 else f" (budget scaled x{info['scale']:g})"
    out_dir = Path(run_dir) / "figures"
    out_dir.mkdir(exist_ok=True)  # write_report checked that no link is in the way
    written = []
    table = scoring.scores(data["episodes"]["deterministic"])
    curves_by: dict[tuple, list] = defaultdict(list)
    for c in data["curves"]:
        curves_by[(c["domain"], c["agent"])].append(c)

    for domain, plan in resolved["domains"].items():
        agents = [a for a in resolved["agents"] if (domain, a) in curves_by or a in table.get(domain, {})]
        steps, blocks = plan["steps"], DomainProtocol(domain, plan).blocks
        final_block = domain == "nchain" and blocks > 1
        start = steps - steps // blocks if final_block else 0
        fig, ax = plt.subplots(figsize=(6, 4))
        for agent in agents:
            x, per_seed = _binned(curves_by[(domain, agent)], steps, start, per_step=final_block)
            if not per_seed:
                continue
            y = np.array(list(per_seed.values()))
            seen = ~np.isnan(y).all(axis=0)  # windows in which some seed finished an episode
            mean, std = np.nanmean(y[:, seen], axis=0), scoring.seed_std(y[:, seen])
            x = x[seen]
            ax.plot(x - start, mean, label=agent)
            ax.fill_between(x - start, mean - std, mean + std, alpha=0.2)
        if final_block:
            ax.set_xlabel("steps into the final block")
            ax.set_ylabel("reward per time step")
            ax.set_title(f"{domain}: final block after resampling{budget_note}")
        else:
            ax.set_xlabel("environment steps")
            ax.set_ylabel("episode return (training)")
            ax.set_title(f"{domain}: training{budget_note}")
        written.append(_save(fig, ax, out_dir / f"{domain.replace('/', '-')}-training.png"))

        splits = list(plan["splits"])
        if domain in table:
            fig, ax = plt.subplots(figsize=(6, 4))
            width = 0.8 / max(1, len(agents))
            for k, agent in enumerate(agents):
                cells = table[domain].get(agent, {})
                means = [cells.get(s, {}).get("mean", np.nan) for s in splits]
                stds = [cells.get(s, {}).get("std", 0.0) for s in splits]
                ax.bar(np.arange(len(splits)) + k * width, means, width, yerr=stds, capsize=3, label=agent)
            ax.set_xticks(np.arange(len(splits)) + width * (len(agents) - 1) / 2, splits)
            ax.set_ylabel("mean evaluation return (std across seeds)")
            ax.set_title(f"{domain}: generalisation{budget_note}")
            written.append(_save(fig, ax, out_dir / f"{domain.replace('/', '-')}-splits.png"))
    if swept is None:
        swept = sweep_curves(data)
    if swept:
        written += sweep_report.figures(swept, out_dir, _save)
    return written


def _save(fig: Any, ax: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    if ax.get_legend_handles_labels()[0]:  # a short run may have no finished training episode to plot
        ax.legend()
    fig.tight_layout()
    image = io.BytesIO()
    fig.savefig(image, dpi=100, format=path.suffix.lstrip(".") or "png")
    plt.close(fig)
    safefs.write_bytes(path, image.getvalue())
    return path


def _fmt(x: float) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.2f}"


ENGINES = ("pybullet", "mujoco", "dmc")


def engines_side_by_side(table: dict[str, Any]) -> list[str]:
    """A task run on several engines (``pybullet/ant``, ``mujoco/ant``, ``dmc/ant``): one row per agent and
    split, one column per engine, each ``mean +- std (split / train)``. Returns differ in scale between
    engines (dm_control's rewards are in [0, 1] per step), so the ratio to the agent's own train mean
    is the number to compare across them."""
    tasks: dict[str, dict[str, str]] = defaultdict(dict)
    for domain in table:
        engine, _, task = domain.partition("/")
        if engine in ENGINES:
            tasks[task][engine] = domain
    lines: list[str] = []
    for task, by_engine in tasks.items():
        if len(by_engine) < 2:
            continue
        engines = [e for e in ENGINES if e in by_engine]
        if not lines:
            lines += [
                "",
                "## Engines side by side",
                "",
                "Each cell: mean +- std across seeds (split mean / train mean, when the train mean is positive). "
                "Absolute returns are not comparable across engines; the ratios are.",
            ]
        lines += ["", f"### {task}", "", "| agent | split | " + " | ".join(by_engine[e] for e in engines) + " |"]
        lines.append("|---|---|" + "---|" * len(engines))
        agents = list(dict.fromkeys(a for e in engines for a in table[by_engine[e]]))
        for agent in agents:
            splits = list(dict.fromkeys(s for e in engines for s in table[by_engine[e]].get(agent, {})))
            for split in splits:
                cells = []
                for e in engines:
                    scores = table[by_engine[e]].get(agent, {})
                    cell = scores.get(split)
                    if cell is None:
                        cells.append("-")
                        continue
                    train = scores.get("train", {}).get("mean")
                    ratio = f" ({cell['mean'] / train:.2f})" if train and train > 0 else ""
                    cells.append(f"{_fmt(cell['mean'])} +- {_fmt(cell['std'])}{ratio}")
                lines.append(f"| {agent} | {split} | " + " | ".join(cells) + " |")
    return lines


def markdown(
    data: dict[str, Any],
    figures_written: list[Path],
    traces: list[dict[str, Any]] | None = None,
    swept: dict[str, Any] | None = None,
    found_effects: dict[str, dict[str, Any]] | None = None,
) -> str:
    """``report.md``: the run's budget and jobs, its scores in each mode (with effects and sweeps), the paper's
    claims where the suite has them, its traces and figures."""
    info = data["info"]
    lines = [f"# capbench report: {info['suite']} ({info['run_hash']})", ""]
    lines.append(info.get("description") or "")
    lines.append("")
    lines += _run_lines(data)
    if found_effects is None:
        found_effects = _effects_by_mode(data)
    if swept is None:
        swept = sweep_curves(data)
    lines += _score_lines(data, found_effects, swept)
    if data["episodes"]["stochastic"]:
        lines += _stochastic_lines(data, found_effects, swept)
    if info["suite"] in PAPER_SUITES:
        lines += claims.markdown(claims.claims(data))
    if traces:
        lines += [
            "",
            "## Traces",
            "",
            "rerun recordings (`bench trace RUN --job J --open`, or `rerun FILE`): a job's evaluation recording holds "
            "its traced episodes of every split, side by side:",
            "",
        ]
        lines += [f"- [{t['job_id']} / {t['split']}]({t['file']})" for t in traces]
    if figures_written:
        lines += ["", "## Figures", ""]
        lines += [f"![{p.stem}](figures/{p.name})" for p in figures_written]
    lines.append("")
    return "\n".join(lines)


def _run_lines(data: dict[str, Any]) -> list[str]:
    """The report's "Budget actually used": the budget per domain, the suite's splits, the jobs and what failed."""
    info = data["info"]
    resolved = info["resolved"]
    jobs = data["jobs"]
    failed = [j["job_id"] for j in jobs if j["status"] == "failed"]
    pending = [j["job_id"] for j in jobs if j["status"] not in ("done", "failed")]
    lines: list[str] = []
    if (warning := unfinished(jobs)) is not None:
        lines += [f"**Note: {warning}.**", ""]
    scale = info["scale"]
    lines.append("## Budget actually used")
    lines.append("")
    if scale != 1.0:
        lines.append(
            f"**This run is scaled: every training budget is x{scale:g} the suite's.** "
            "Scaled budgets do not test the paper's claims."
        )
        lines.append("")
    protocol = Protocol(resolved)
    lines.append("| domain | steps per job | seeds | draws per split | splits | trains on |")
    lines.append("|---|---|---|---|---|---|")
    for domain, plan in resolved["domains"].items():
        splits = ", ".join(plan["splits"])
        train = protocol.domain(domain).train
        trains_on = "train (nominal)" if train == "train" else f"{train} (domain-randomised)"
        numbers = protocol.domain(domain).seed_numbers
        seeds = f"{plan['seeds']} ({numbers[0]}-{numbers[-1]})" if numbers.start else str(plan["seeds"])
        lines.append(f"| {domain} | {plan['steps']:,} | {seeds} | {plan['eval_episodes']} | {splits} | {trains_on} |")
    lines.append("")
    visible = protocol.context_visible
    if visible:
        shown = "; ".join(f"{d}: {', '.join(domains.observed_names(d))}" for d in visible)
        lines += [
            "**Context visible** (`observe_params`): the agents observe the factors in force, appended to the "
            f"observation in training and evaluation ({shown}). Such a run measures acting on known physics, "
            "not inferring it, and is not comparable with a run that hides them.",
            "",
        ]
    if protocol.split_ranges:
        lines += ["Splits the suite defines (factors of each engine's nominal; parameters not named stay nominal):", ""]
        for name, ranges in protocol.split_ranges.items():
            shown = "; ".join(f"{param} {union_text(union)}" for param, union in ranges.items())
            lines.append(f"- **{name}**: {shown}")
        lines.append("")
    lines.append(
        f"Jobs: {len(jobs)} in all, {sum(j['status'] == 'done' for j in jobs)} done, "
        f"{len(failed)} failed, {len(pending)} not finished. Versions: "
        + ", ".join(f"{k} {v}" for k, v in info["versions"].items())
    )
    lines += ["", f"Training: {training_line(resolved)}."]
    if failed:
        lines += ["", "Failed jobs (rerun the same `bench run` command to retry them): " + ", ".join(failed)]
    broken = data.get("failed_episodes", [])
    if broken:
        lines += [
            "",
            f"Failed evaluation episodes ({len(broken)}; not scored, so the splits below average the others):",
            "",
        ]
        lines += [
            f"- {e['job_id']} / {e['split']} #{e['idx']} ({e.get('mode', 'deterministic')}): {e['reason']}"
            for e in broken
        ]
    if data.get("notes"):
        lines += ["", "Notes from the workers:", ""] + [f"- {n['note']}" for n in data["notes"]]
    lines.append("")
    return lines


def _score_lines(data: dict[str, Any], found_effects: dict[str, dict[str, Any]], swept: dict[str, Any]) -> list[str]:
    """The report's "Scores" (deterministic mode): per domain, the table and CLAC's probability of improvement;
    the engines side by side, the effects and the sweeps."""
    episodes = data["episodes"]["deterministic"]
    table = scoring.scores(episodes)
    better = scoring.improvements(episodes)
    paired = scoring.improvements(episodes, paired=True)
    lines = ["## Scores", ""]
    lines.append(
        "A seed's score is its mean evaluation return over the split's frozen draws; mean and std (ddof 1) are "
        "across seeds, IQM with a 95% bootstrap interval over seeds, gap = train mean minus split mean. Worst and "
        "CVaR 10% are per seed (its lowest return, the mean of its lowest 10% of returns), then averaged across "
        "seeds with a 95% bootstrap interval of that mean."
    )
    for domain, agents in table.items():
        lines += _score_table(domain, agents)
        if domain in better:
            lines += [
                "",
                "Probability that CLAC beats each agent, over all seed pairs (rliable's) and, in brackets, "
                "seed against the same seed (the same chains and draws): "
                + "; ".join(
                    f"{split}: "
                    + ", ".join(f"vs {o} {p:.2f} ({paired[domain][split][o]:.2f})" for o, p in others.items())
                    for split, others in better[domain].items()
                ),
            ]
    lines += engines_side_by_side(table)
    lines += effects.markdown(found_effects.get("deterministic", {}))
    if swept:
        lines += sweep_report.markdown(swept)
    return lines


def _stochastic_lines(
    data: dict[str, Any], found_effects: dict[str, dict[str, Any]], swept: dict[str, Any]
) -> list[str]:
    """The report's "Scores, stochastic evaluation": the same tables, effects and sweeps in the stochastic mode."""
    sampled = scoring.scores(data["episodes"]["stochastic"])
    sampled_paired = scoring.improvements(data["episodes"]["stochastic"], paired=True)
    lines = [
        "",
        "## Scores, stochastic evaluation",
        "",
        "The same draws with actions sampled from each policy, the noise seeded from the draw (the same for "
        "every agent): the authors' CLAC always sampled at test time, their SAC took its mean action.",
    ]
    same = scoring.acts_deterministically(data["episodes"])
    for domain, agents in sampled.items():
        lines += _score_table(f"{domain} (stochastic)", agents)
        if same.get(domain):
            lines += [
                "",
                f"{', '.join(same[domain])}: the stochastic episodes are the deterministic ones, episode for "
                "episode (a deterministic policy, such as TD3's, samples nothing), so these rows repeat that "
                "agent's deterministic scores.",
            ]
        if domain in sampled_paired:
            lines += [
                "",
                "Probability that CLAC beats each agent, seed against the same seed: "
                + "; ".join(
                    f"{split}: " + ", ".join(f"vs {o} {p:.2f}" for o, p in others.items())
                    for split, others in sampled_paired[domain].items()
                ),
            ]
    lines += effects.markdown(found_effects.get("stochastic", {}), "stochastic")
    if swept:
        lines += sweep_report.markdown(swept, "stochastic")
    return lines


def _score_table(title: str, agents: dict[str, dict[str, dict[str, Any]]]) -> list[str]:
    """One domain's scores, ``{agent: {split: cell}}``, as a Markdown table under a ``###`` heading."""
    lines = ["", f"### {title}", ""]
    lines.append("| agent | split | mean | std | IQM [95% CI] | gap | worst [95% CI] | CVaR 10% [95% CI] | seeds |")
    lines.append("|---|---|---|---|---|---|---|---|---|")
    for agent, splits in agents.items():
        for split, c in splits.items():
            lines.append(
                f"| {agent} | {split} | {_fmt(c['mean'])} | {_fmt(c['std'])} | {_fmt(c['iqm'])} "
                f"[{_fmt(c['ci_low'])}, {_fmt(c['ci_high'])}] | {_fmt(c['gap'])} | {_fmt(c['worst'])} "
                f"[{_fmt(c['worst_ci_low'])}, {_fmt(c['worst_ci_high'])}] | {_fmt(c['cvar10'])} "
                f"[{_fmt(c['cvar10_ci_low'])}, {_fmt(c['cvar10_ci_high'])}] | {c['n_seeds']} |"
            )
    return lines


def training_line(resolved: dict[str, Any]) -> str:
    """How the run's agents trained: as populations (precision, device) or one SB3 process per job."""
    training = resolved.get("training")
    trainers = training["trainer"] if training else dict.fromkeys(resolved["agents"], "sb3")
    populations = [a for a, t in trainers.items() if t == "population"]
    per_job = [a for a, t in trainers.items() if t == "sb3"]
    parts = []
    if populations:
        parts.append(f"{', '.join(populations)} as populations ({training['precision']}, {training['device']})")
    if per_job:
        parts.append(f"{', '.join(per_job)} one SB3 process per job")
    return "; ".join(parts)


#: the version of ``bench report --json``'s layout (docs/harness.md, "Scores"); 1 had the domains at the top
#: with a ``"stochastic"`` key among them
REPORT_SCHEMA = 2


def write_report(run_dir: Path) -> dict[str, Any]:
    """Write ``report.md`` and ``figures/`` into the run directory; return the scores (what ``--json`` prints):
    ``{"schema": 2, "scores": {mode: {domain: {agent: {split: {...}}}}}}``, one mode per evaluation mode the
    run has. For the suites that reproduce the paper it also holds ``"claims"`` (each claim's comparisons
    and verdict, :mod:`bench.results.claims`) and, with one task on several engines, ``"claims_across_engines"``.
    """
    safefs.check_tree(Path(run_dir), "run directory")  # one someone sent you may hold links (report.md -> ~/.bashrc)
    data = load(run_dir)
    swept, found_effects = sweep_curves(data), _effects_by_mode(data)  # once, for the figures, report.md and JSON
    written = figures(data, run_dir, swept)
    safefs.write_text(
        Path(run_dir) / "report.md", markdown(data, written, trace_listing(run_dir), swept, found_effects)
    )
    out: dict[str, Any] = {
        "schema": REPORT_SCHEMA,
        "scores": {mode: scoring.scores(episodes) for mode, episodes in data["episodes"].items() if episodes},
        "effects": found_effects,
    }
    if swept:
        out["sweeps"] = swept
    if data["info"]["suite"] in PAPER_SUITES:
        out["claims"] = claims.claims(data)
        if side_by_side := claims.across_engines(out["claims"]):
            out["claims_across_engines"] = side_by_side
    return out


def export_csv(run_dir: Path, path: Path) -> None:
    """Every evaluation episode, one row each, with its mode and its factors as columns."""
    data = load(run_dir)
    rows = [{**e, "mode": mode} for mode, episodes in data["episodes"].items() for e in episodes]
    columns = ("job_id", "domain", "agent", "seed", "split", "idx", "return", "length", "mode")
    _write_wide_csv(path, columns, rows, "params")


def _write_wide_csv(path: Path, columns: tuple[str, ...], rows: list[dict[str, Any]], factors: str) -> None:
    """``rows`` as CSV: ``columns``, then one column per name found in any row's ``factors`` dict (empty where a
    row lacks it)."""

    names = sorted({k for r in rows for k in r[factors]})
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow([*columns, *names])
        for r in rows:
            writer.writerow([r[c] for c in columns] + [r[factors].get(n, "") for n in names])


SCORE_COLUMNS = ("mean", "std", "iqm", "ci_low", "ci_high", "gap", *scoring.TAIL_STATS, "n_seeds")


def export_scores_csv(run_dir: Path, path: Path) -> None:
    """Every cell's scores, one row per (mode, domain, agent, split): what report.md's tables show."""

    data = load(run_dir)
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["mode", "domain", "agent", "split", *SCORE_COLUMNS])
        for mode, episodes in data["episodes"].items():
            for domain, agents in scoring.scores(episodes).items():
                for agent, splits in agents.items():
                    for split, cell in splits.items():
                        writer.writerow([mode, domain, agent, split, *(cell[c] for c in SCORE_COLUMNS)])


def export_sweep_csv(run_dir: Path, path: Path) -> None:
    """Every sweep point's score, one row per (mode, domain, agent, point), the swept factors as columns."""
    swept = sweep_curves(load(run_dir))
    rows = []
    for mode, by_domain in swept.items():
        for domain, agents in by_domain.items():
            for agent, cell in agents.items():
                for kind in ("1d", "2d"):
                    for name, curve in cell.get(kind, {}).items():
                        for p in curve["points"]:
                            rows.append({"mode": mode, "domain": domain, "agent": agent, "sweep": name, **p})
    columns = ("mode", "domain", "agent", "sweep", "mean", "ci_low", "ci_high", "n_seeds", "episodes")
    _write_wide_csv(path, columns, rows, "factors")


def trace_listing(run_dir: Path) -> list[dict[str, Any]]:
    """Every recording of a run: ``{"job_id", "split", "splits", "file", "bytes", "returns"}``.

    ``split`` is ``training`` for a job's training recording, the splits it holds for a job's evaluation recording
    (``traces/<job>.rrd``; a run before 2026-12-23 kept one per split, ``<job>-<split>.rrd``); ``returns`` are
    its traced episodes' returns.
    """
    run_dir = Path(run_dir)
    traced: dict[str, list[float]] = defaultdict(list)
    held: dict[str, tuple[str, list[str]]] = {}  # a job's recording: its job and the splits it holds
    data = load(run_dir)
    for e in data["episodes"]["deterministic"]:
        if e["trace"]:
            traced[e["trace"]].append(e["return"])
            _, holds = held.setdefault(e["trace"], (e["job_id"], []))
            if e["split"] not in holds:
                holds.append(e["split"])
    out = []
    for path in sorted((run_dir / "traces").glob("*.rrd")) if (run_dir / "traces").is_dir() else []:
        name = path.stem
        splits = None
        if (mine := held.get(f"traces/{path.name}")) is not None and name == mine[0]:  # a job's, every split
            order = list(domains.SPLIT_NAMES)  # train, random, extreme first; a suite's own splits after them
            splits = sorted(mine[1], key=lambda sp: (order.index(sp) if sp in order else len(order), sp))
            job_id, split = mine[0], ", ".join(splits)
        elif (one := re.match(r"^(.+)-([A-Za-z0-9_]+)-(deterministic|stochastic)-(\d+)$", name)) is not None:
            job_id, split = one.group(1), f"{one.group(2)} ({one.group(3)} #{one.group(4)})"  # bench trace --worst's
        elif two := re.match(r"^(.+)-compare-([A-Za-z0-9_]+)-([A-Za-z0-9_]+)-(deterministic|stochastic)$", name):
            job_id, split = two.group(1), f"{two.group(2)} vs {two.group(3)} ({two.group(4)})"  # --compare's
        else:
            job_id, _, split = name.rpartition("-")
        out.append(
            {
                "job_id": job_id,
                "split": split,
                "splits": splits if splits is not None else [split],  # what `bench trace --split` matches
                "file": f"traces/{path.name}",
                "bytes": path.stat().st_size,
                "returns": traced.get(f"traces/{path.name}", []),
            }
        )
    return out
