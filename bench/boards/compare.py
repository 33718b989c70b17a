"""Two results of the same protocol side by side, seed by seed: ``bench compare A B``.

A and B are each a run directory, a board (its folder or its name, ``./leaderboards`` then the shipped
boards) with the entries of one trainer and precision (``leaderboards/paper#population,bf16``), or one
entry (``quick/sac``, or its ``.json``). Seed k of A and seed k of B share their initial weights,
warm-up actions, minibatch stream and draws (docs/fidelity.md, "Common random numbers"), so the
comparison is **paired**: per domain, agent, evaluation mode and split, the mean over common seeds
of ``B - A`` with a 95% percentile bootstrap interval over seed indices (:func:`bench.results.claims.paired_interval`).

Also per domain and agent, the seeds that **failed to learn** on each side: a seed fails when its
train-split mean return is below ``FAILED`` (half) of that agent's median train return over seeds
(robots, where returns are positive; the N-chain's returns are negative and are not judged). And
every claim's verdict on each side, with whether they agree, judged with the same intervals on both:
claim 2's over seeds and draws where both sides carry their episodes, over seeds alone where either
does not (``"interval"`` in each row), and behind each verdict every comparison's estimate, interval
and verdict on both sides (``"comparisons"``: ``{"quantity", "versus", "a", "b"}``, the claims' own rows).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from bench.boards import checks, schema, tables, verification
from bench.plan.job import MODES
from bench.results import claims, scoring
from bench.results.report import load

FAILED = 0.5


def _seedwise(by_agent: dict[str, dict[str, dict[int, float]]]) -> dict[str, dict[str, dict[int, float]]]:
    return {
        a: {split: {int(s): float(v) for s, v in seeds.items()} for split, seeds in p.items()}
        for a, p in by_agent.items()
    }


def load_side(spec: str) -> dict[str, Any]:
    """``{"label", "scores": {mode: {domain: {agent: {split: {seed: value}}}}}, "claims": [...]}`` of a run
    directory, or of a board's entries of one trainer and precision (``FOLDER#trainer,precision``)."""
    path_text, _, group = spec.partition("#")
    path = Path(path_text)
    if (path / "results.sqlite").is_file():
        if group:
            raise ValueError(f"{spec!r}: '#trainer,precision' selects entries of a board, not part of a run")
        data = load(path)
        scores = {m: scoring.seed_scores(e) for m, e in data["episodes"].items() if e or m == "deterministic"}
        agents = {a for by_agent in scores["deterministic"].values() for a in by_agent}
        found = claims.claims(data) if claims.REFERENCE in agents else []
        over_seeds = claims.claims(data, draws=False) if claims.REFERENCE in agents else []
        return {"label": spec, "scores": scores, "claims": found, "claims_over_seeds": over_seeds}
    if path.is_dir() and any(path.glob("*.json")):
        return _board_side(path, group, spec)
    if not path.exists() and (board := schema.find_board(path_text)) is not None:  # a board by its name: paper
        return _board_side(board, group, spec)
    if not path.is_dir() and (path.suffix == ".json" or "/" in path_text):  # one entry: quick/sac, or its file
        if group:
            raise ValueError(f"{spec!r}: '#trainer,precision' selects entries of a board; this names one entry")
        entry = schema.find_entry(path_text)
        return _board_side(entry.parent, "", spec, only=entry.stem)
    raise ValueError(
        f"{spec!r} is neither a run directory (with results.sqlite), a board (leaderboards/<suite> or its name, "
        "optionally #trainer,precision) nor an entry (BOARD/NAME or its .json)"
    )


def _board_side(folder: Path, group: str, spec: str, only: str | None = None) -> dict[str, Any]:
    """A board's verified entries (of one trainer and precision with ``group``; the one entry ``only``)."""
    entries, problems = verification.checked_entries(
        folder.name, schema.official_resolved(folder.name), *checks.read_board(folder.parent, folder.name)
    )
    if only is not None:
        if only not in entries:
            why = "; ".join(problems.get(only, ["no such entry"]))
            raise ValueError(f"{spec!r}: entry {only!r} of board {folder.name!r} ({folder}) does not hold: {why}")
        entries = {only: entries[only]}
    if group:
        trainer, _, precision = group.partition(",")
        entries = {n: e for n, e in entries.items() if (e.trainer, e.precision) == (trainer, precision)}
    # one entry per agent and domain: a board of per-engine entries (cross-sim) has several per agent
    by_domain: dict[str, dict[str, tuple[str, Any]]] = {}
    for name, e in sorted(entries.items()):
        for domain in schema.ranked(e)[0]:
            held = by_domain.setdefault(domain, {})
            if e.agent.name in held:
                raise ValueError(
                    f"{spec!r}: two entries of agent {e.agent.name!r} on {domain} ({held[e.agent.name][0]}, {name}); "
                    "select one trainer and precision with #trainer,precision"
                )
            held[e.agent.name] = (name, e)
    if not by_domain:
        raise ValueError(f"{spec!r}: no entry that verifies" + (f" ({', '.join(problems)} do not)" if problems else ""))
    scores: dict[str, dict[str, dict[str, Any]]] = {}
    for mode in MODES:
        for domain, by_agent in by_domain.items():
            for agent, (_, e) in by_agent.items():
                if domain in e.seeds(mode):
                    scores.setdefault(mode, {}).setdefault(domain, {})[agent] = e.seeds(mode)[domain]
        scores[mode] = {d: _seedwise(by) for d, by in scores.get(mode, {}).items()}
    judged = {}
    for domain, by_agent in sorted(by_domain.items()):
        if claims.REFERENCE not in by_agent:
            continue
        if copies := tables.identical_across_agents({a: [c] for a, c in by_agent.items()}, domain):
            raise ValueError(f"{spec!r}: {copies} on {domain}; an agent's label is its submitter's word")
        run = by_agent[claims.REFERENCE][1].trained_in  # the claims pair seed k within one training run
        judged[domain] = {a: e for a, (_, e) in by_agent.items() if e.trained_in == run}
    found, over_seeds = tables.domain_claims(judged), tables.domain_claims(judged, draws=False)
    return {
        "label": spec,
        "scores": {m: s for m, s in scores.items() if s},
        "claims": found,
        "claims_over_seeds": over_seeds,
    }


def failed_seeds(train: dict[int, float]) -> list[int]:
    """Seeds whose train-split mean return is below ``FAILED`` of the agent's median (none when it is <= 0)."""
    if not train:
        return []
    median = float(np.median(list(train.values())))
    return sorted(s for s, v in train.items() if median > 0 and v < FAILED * median)


def compare(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """The paired comparison of two sides from :func:`load_side`."""
    rows, failures = [], []
    for mode in sorted(set(a["scores"]) & set(b["scores"])):
        for domain in sorted(set(a["scores"][mode]) & set(b["scores"][mode])):
            for agent in sorted(set(a["scores"][mode][domain]) & set(b["scores"][mode][domain])):
                mine, theirs = a["scores"][mode][domain][agent], b["scores"][mode][domain][agent]
                for split in _common_splits(mine, theirs):
                    est = claims.paired_interval(theirs[split], mine[split], claims.mean_difference)
                    common = sorted(set(mine[split]) & set(theirs[split]))
                    rows.append(
                        {
                            "mode": mode,
                            "domain": domain,
                            "agent": agent,
                            "split": split,
                            "n_seeds": est[3],
                            "a_mean": float(np.mean([mine[split][s] for s in common])) if common else None,
                            "b_mean": float(np.mean([theirs[split][s] for s in common])) if common else None,
                            "difference": est[0],
                            "ci_low": est[1],
                            "ci_high": est[2],
                            "verdict": "differ" if claims.side(est[1], est[2]) != "inconclusive" else "same",
                            "seeds": [{"seed": s, "a": mine[split][s], "b": theirs[split][s]} for s in common],
                        }
                    )
                if mode == "deterministic" and claims.is_robot(domain) and "train" in mine and "train" in theirs:
                    failures.append(
                        {
                            "domain": domain,
                            "agent": agent,
                            "a_failed": failed_seeds(mine["train"]),
                            "b_failed": failed_seeds(theirs["train"]),
                        }
                    )
    verdicts = []

    def keyed(found: list[dict[str, Any]]) -> dict[tuple, dict[str, Any]]:
        return {(c["claim"], c["domain"], c.get("mode")): c for c in found}

    a_seeds, b_claims, b_seeds = (
        keyed(a.get("claims_over_seeds", [])),
        keyed(b["claims"]),
        keyed(b.get("claims_over_seeds", [])),
    )
    for key, c in keyed(a["claims"]).items():
        other = b_claims.get(key)
        if other is None:
            continue
        interval = _interval(c) if _interval(c) == _interval(other) else claims.SEEDS_ONLY
        if interval != _interval(c) or interval != _interval(other):  # like with like: both over seeds alone
            c, other = a_seeds.get(key, c), b_seeds.get(key, other)
        theirs = {(r.get("quantity"), r.get("versus")): r for r in other["comparisons"]}
        verdicts.append(
            {
                "claim": c["claim"],
                "domain": c["domain"],
                "mode": c.get("mode"),
                "a": c["verdict"],
                "b": other["verdict"],
                "same": c["verdict"] == other["verdict"],
                "interval": interval,
                "comparisons": [
                    {"quantity": r.get("quantity"), "versus": r.get("versus"), "a": r, "b": theirs[key]}
                    for r in c["comparisons"]
                    if (key := (r.get("quantity"), r.get("versus"))) in theirs
                ],
            }
        )
    return {
        "a": a["label"],
        "b": b["label"],
        "rows": rows,
        "unpaired": unpaired(a["scores"], b["scores"]),
        "failures": failures,
        "claims": verdicts,
    }


def unpaired(a: dict[str, Any], b: dict[str, Any]) -> list[dict[str, Any]]:
    """What one side has and the other lacks, so nothing drops out of a comparison unsaid: at the first level
    that differs (a mode, a domain, an agent, a split, seeds), ``{"mode", "domain", "agent", "split", "seeds",
    "only_in"}`` with the levels below it ``None`` (``"seeds"`` lists seeds of a split that only one side has)."""
    found: list[dict[str, Any]] = []
    levels = ("mode", "domain", "agent", "split")

    def walk(x: dict[str, Any], y: dict[str, Any], path: tuple[str, ...]) -> None:
        if len(path) == len(levels):  # {seed: value} on both sides
            for side, mine, theirs in (("A", x, y), ("B", y, x)):
                if extra := sorted(set(mine) - set(theirs)):
                    found.append({**dict(zip(levels, path, strict=True)), "seeds": extra, "only_in": side})
            return
        for key in sorted(set(x) | set(y)):
            if key in x and key in y:
                walk(x[key], y[key], (*path, key))
                continue
            row = dict.fromkeys(levels) | dict(zip(levels, (*path, key), strict=False))
            found.append({**row, "seeds": None, "only_in": "A" if key in x else "B"})

    walk(a, b, ())
    return found


def unpaired_text(u: dict[str, Any]) -> str:
    """One row of :func:`unpaired` as words: ``deterministic / nchain / sac / train: seeds 4``."""
    what = " / ".join(str(u[k]) for k in ("mode", "domain", "agent", "split") if u[k] is not None)
    return what + (f": seeds {', '.join(map(str, u['seeds']))}" if u["seeds"] is not None else "")


def _common_splits(mine: dict[str, Any], theirs: dict[str, Any]) -> list[str]:
    """The splits both sides have: the paper's three in their order, then a suite's own, by name."""
    common = set(mine) & set(theirs)
    paper = [s for s in ("train", "random", "extreme") if s in common]
    return paper + sorted(common - set(paper))


def _interval(claim: dict[str, Any]) -> str:
    """What a claim's intervals resampled: seeds and draws only if every comparison's did."""
    kinds = {c.get("interval", claims.SEEDS_ONLY) for c in claim["comparisons"] if c["estimate"] is not None}
    return claims.SEEDS_AND_DRAWS if kinds == {claims.SEEDS_AND_DRAWS} else claims.SEEDS_ONLY


def _number(x: float | None) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.4g}"


def markdown(result: dict[str, Any]) -> str:
    lines = [
        f"# {result['a']} (A) against {result['b']} (B), seed by seed",
        "",
        "Paired over common seeds: B - A of the seeds' mean returns, its mean and 95% bootstrap interval over seed "
        "indices; `differ` where the interval excludes 0.",
        "",
        "| mode | domain | agent | split | seeds | A mean | B mean | B - A [95% CI] | |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        interval = f"{_number(r['difference'])} [{_number(r['ci_low'])}, {_number(r['ci_high'])}]"
        lines.append(
            f"| {r['mode']} | {r['domain']} | {r['agent']} | {r['split']} | {r['n_seeds']} | {_number(r['a_mean'])} | "
            f"{_number(r['b_mean'])} | {interval} | {r['verdict']} |"
        )
    differ = sum(r["verdict"] == "differ" for r in result["rows"])
    lines += ["", f"{differ} of {len(result['rows'])} cells differ at 95%.", ""]
    if result.get("unpaired"):
        lines += ["Not compared, since only one side has it:", "", "| only in | what |", "|---|---|"]
        lines += [f"| {u['only_in']} | {unpaired_text(u)} |" for u in result["unpaired"]]
        lines.append("")
    if result["failures"]:
        lines += [
            f"Seeds that failed to learn (train return below {FAILED:g} of the agent's median):",
            "",
            "| domain | agent | A | B |",
            "|---|---|---|---|",
        ]
        for f in result["failures"]:
            lines.append(
                f"| {f['domain']} | {f['agent']} | {', '.join(map(str, f['a_failed'])) or 'none'} | "
                f"{', '.join(map(str, f['b_failed'])) or 'none'} |"
            )
        lines.append("")
    lines += _seed_tables(result["rows"])
    if result["claims"]:
        lines += [
            "Claim verdicts, each pair judged with the same intervals: claim 2's over seeds and draws where both "
            "sides carry their episodes, over seeds alone where either does not.",
            "",
            "| claim | domain | mode | A | B | same | intervals over |",
            "|---|---|---|---|---|---|---|",
        ]
        for c in result["claims"]:
            same = "yes" if c["same"] else "no"
            lines.append(
                f"| {c['claim']} | {c['domain']} | {c['mode']} | {c['a']} | {c['b']} | {same} | {c['interval']} |"
            )
        same = sum(c["same"] for c in result["claims"])
        lines += ["", f"{same} of {len(result['claims'])} claim verdicts are the same.", ""]
        lines += _claim_rows(result["claims"])
    return "\n".join(lines)


def _estimate(claim: int, row: dict[str, Any]) -> str:
    """A claim comparison as the boards and reports print it (one formatter: same digits, same † mark)."""
    return "n/a" if row.get("estimate") is None else claims.estimate_text({"claim": claim}, row)


def _claim_rows(verdicts: list[dict[str, Any]]) -> list[str]:
    """Every comparison behind the claims' verdicts, A's estimate and verdict beside B's."""
    rows = [(v, c) for v in verdicts for c in v.get("comparisons", [])]
    if not rows:
        return []
    lines = [
        "Behind the verdicts, each comparison on both sides (estimate [95% CI], † where claim 2's interval is over "
        "seeds only; verdict, `-`: reported, not judged):",
        "",
        "| claim | domain | mode | quantity | versus | A | A verdict | B | B verdict |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for v, c in rows:
        a, b = _estimate(v["claim"], c["a"]), _estimate(v["claim"], c["b"])
        lines.append(
            f"| {v['claim']} | {v['domain']} | {v['mode']} | {c['quantity']} | {c['versus']} | {a} | "
            f"{c['a'].get('verdict') or '-'} | {b} | {c['b'].get('verdict') or '-'} |"
        )
    return [*lines, ""]


def _seed_tables(rows: list[dict[str, Any]]) -> list[str]:
    """Per domain and agent, every common seed's mean return on each split, A beside B (deterministic mode)."""
    lines: list[str] = []
    tables: dict[tuple[str, str], dict[str, dict[int, tuple[float, float]]]] = {}
    for r in rows:
        if r["mode"] == "deterministic":
            cells = tables.setdefault((r["domain"], r["agent"]), {})
            cells[r["split"]] = {p["seed"]: (p["a"], p["b"]) for p in r["seeds"]}
    for (domain, agent), splits in tables.items():
        seeds = sorted({s for by_seed in splits.values() for s in by_seed})
        header = " | ".join(f"{split} A | {split} B" for split in splits)
        lines += [
            f"Seed by seed, {domain}, {agent} (deterministic evaluation; mean return of each seed):",
            "",
            f"| seed | {header} |",
            "|---" * (1 + 2 * len(splits)) + "|",
        ]
        for seed in seeds:
            values = " | ".join(
                " | ".join(_number(v) for v in by_seed.get(seed, (None, None))) for by_seed in splits.values()
            )
            lines.append(f"| {seed} | {values} |")
        lines.append("")
    return lines
