"""The replicate campaign's report as markdown (campaigns/replicates_v1.yaml), read off committed files only: its
cells (``benchmarks/results/replicates_v1/``, what ``fardp-lab campaign export-cells`` and ``fardp eval --cell``
write) and, for training seed 0, the re-test's cells of the networks it shares (``retest_v4.json``). Both are
imported into a throwaway lab, which checks every cell against the spec and reports its state and verdicts; this
script formats what the lab says, and reads the latency fields (which the lab's export does not carry) from the
committed JSONL of the cells the lab reports done. docs/replicates.md holds the block between two marker lines.

    python benchmarks/replicates_report.py                          # print the block
    python benchmarks/replicates_report.py --write docs/replicates.md docs/results.md README.md  # replace the blocks
    python benchmarks/replicates_report.py --check docs/replicates.md docs/results.md README.md  # exit 1 if stale

The block: how many cells are in (and which are missing), each network's k/n per cell and block with the cell's
pooled rate, whether the networks of a cell succeed alike (Cochran's Q on the seeds they share: training noise),
the charged latency of each row on the confirmation block, a retrained network beside the re-test's cell of the
same training seed, and the verdicts once every cell is in, each claim beside the re-test's single-network verdict
with its difference over training seeds and what changed. docs/results.md holds a second, shorter block: each
claim's verdict word, interval and change, and the speed claim with the statistic it uses; the README a third,
its list of the paper's claims under their verdict words (the replicates' once every cell is in, the re-test's
single-network verdicts before, and for the claims the replicates do not run).
"""
from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
import textwrap
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchmarks import doc_block  # noqa: E402

SPEC = REPO / "campaigns" / "replicates_v1.yaml"
CELLS = REPO / "benchmarks" / "results" / "replicates_v1"
RETEST = REPO / "benchmarks" / "results" / "retest_v4.json"
CHECKPOINTS = REPO / "benchmarks" / "checkpoints"  # the re-test's committed networks, <task>/<method>/


def shared_with_retest(spec) -> tuple[str, ...]:
    """The spec's rows whose training seed 0 is the re-test's committed network (the row's own run, or the run
    it shares, kept for every task): their final cells are the re-test's."""
    return tuple(r for r in spec.rows
                 if all((CHECKPOINTS / t / spec.rows[spec.owner(r)].method / "manifest.json").is_file()
                        for t in spec.tasks))


BEGIN = "<!-- report of campaigns/replicates_v1.yaml: written by benchmarks/replicates_report.py, do not edit by hand -->"
END = "<!-- end of replicates report -->"
# docs/results.md's summary of the same campaign: each claim's verdict word, interval and change, and the speed
CLAIMS_BEGIN = ("<!-- claims of campaigns/replicates_v1.yaml: written by benchmarks/replicates_report.py, do not edit "
                "by hand -->")
CLAIMS_END = "<!-- end of replicates claims -->"
# the README's list of the paper's claims (short markers: the README has a size limit)
README_BEGIN = "<!-- claims: written by benchmarks/replicates_report.py, do not edit by hand -->"
README_END = "<!-- end of claims -->"


def _cli(*args: str) -> str:
    from backend.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(args))
    if rc != 0:
        raise SystemExit(f"fardp-lab {' '.join(args)}: {err.getvalue().strip()}")
    return out.getvalue()


@contextlib.contextmanager
def _throwaway_lab(prefix: str):
    """A lab folder for the length of a report (the CLI's settings are cached per data folder: cleared after)."""
    from backend.settings import get_settings

    with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
        yield str(Path(tmp) / "lab")
    get_settings.cache_clear()


def campaign_state(cells: Path = CELLS, spec: Path = SPEC) -> dict:
    """The imported campaign: its parsed spec, status (every cell's state), per-trial rows, verdicts per block, the
    re-test's verdicts, and the done confirmation cells' trials with their latency fields (read once: the report's
    latency table, the README's speed and, once every cell is in, results.md's speed line read them)."""
    import json

    from fardp.campaign.spec import load_spec

    parsed = load_spec(spec)
    shared = shared_with_retest(parsed)
    with _throwaway_lab("fardp-replicates-") as lab:
        # the folder holds every cell, the re-test's seed-0 final cells among them (benchmarks/seed0_cells.py)
        _cli("import-results", str(cells), "--spec", str(spec), "--create", "--data-dir", lab)
        name = spec.stem
        state = {"spec": parsed, "shared": shared, "cells": cells,
                 "status": json.loads(_cli("campaign", "status", name, "--json", "--data-dir", lab)),
                 "trials": [json.loads(x) for x in _cli("campaign", "export", name, "--data-dir", lab).splitlines()],
                 "verdicts": json.loads(_cli("campaign", "verdicts", name, "--json", "--data-dir", lab))}
    state["retest_verdicts"] = retest_verdicts()  # what changed since, and the README's claims until every cell is in
    state["confirmation"] = confirmation_trials(state)
    return state


def retest_verdicts(results: Path = RETEST) -> dict:
    """The re-test's verdicts on its final block, from a lab of its own (a trial is imported once per lab, and the
    replicates' lab already holds the re-test's seed-0 cells)."""
    import json

    with _throwaway_lab("fardp-retest-") as lab:
        _cli("import-results", str(results), "--create", "--data-dir", lab)
        blocks = json.loads(_cli("campaign", "verdicts", results.stem, "--json", "--data-dir", lab))
    return next(b for b in blocks if b["block"] == "final")


def _cells_in(status: dict) -> tuple[int, int]:
    """(cells done, cells in the spec): the count each page states until every cell is in."""
    return sum(c["state"] == "done" for c in status["cells"]), len(status["cells"])


def _missing(status: dict) -> list[str]:
    """One line per row: the (task, training seed, block) cells not yet in."""
    from fardp.eval.tables import LABELS, TASK_COLUMNS

    by_row = defaultdict(list)
    for c in status["cells"]:
        if c["state"] != "done":
            by_row[c["row"]].append(c)
    out = []
    for row, cells in by_row.items():
        seeds = sorted({c["train_seed"] for c in cells})
        tasks = [TASK_COLUMNS[t] for t in TASK_COLUMNS if any(c["task"] == t for c in cells)]
        blocks = list(dict.fromkeys(c["block"] for c in cells))  # the spec's order
        out.append(f"{LABELS.get(row, row)}: {len(cells)} (training seeds {', '.join(map(str, seeds))}; "
                   f"{', '.join(tasks)}; {' and '.join(blocks)})")
    return out


def network_table(trials: list[dict], block: str) -> list[str]:
    """Per row and task: each network's k/n on the block, the pooled k/n (Wilson 95%), Cochran's Q across them."""
    from fardp.eval.stats import networks_agree, wilson
    from fardp.eval.tables import LABELS, TASK_COLUMNS, all_rows

    cells: dict[tuple[str, str], dict[int, dict[int, bool]]] = defaultdict(lambda: defaultdict(dict))
    for t in trials:
        if t["block"] == block:
            cells[(t["row"], t["task"])][t["train_seed"]][t["seed"]] = t["success"]
    order = [r for r in all_rows() if any(k[0] == r for k in cells)]
    lines = ["| row | task | training seed 0 | seed 1 | seed 2 | pooled | networks alike (Cochran's Q) |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for row in order:
        for task, col in TASK_COLUMNS.items():
            nets = cells.get((row, task))
            if not nets:
                continue
            per = [f"{sum(nets[s].values())}/{len(nets[s])}" if s in nets else "–" for s in (0, 1, 2)]
            k, n = sum(sum(v.values()) for v in nets.values()), sum(len(v) for v in nets.values())
            lo, hi = wilson(k, n)
            agree = networks_agree(nets)
            q = "–" if agree.pvalue is None else f"Q = {agree.statistic:.1f}, p = {agree.pvalue:.2g} (n = {agree.n})"
            lines.append(f"| {LABELS.get(row, row)} | {col} | " + " | ".join(per) +
                         f" | {k}/{n} ({100 * lo:.0f}–{100 * hi:.0f}%) | {q} |")
    return lines


def retrained_seed0(trials: list[dict], shared: tuple[str, ...]) -> list[str]:
    """A network retrained at training seed 0 beside the re-test's committed cell of that seed (final block)."""
    from fardp.eval.results_file import ResultsFile
    from fardp.eval.stats import mcnemar_paired
    from fardp.eval.tables import LABELS, TASK_COLUMNS
    from fardp.eval.trial_rows import read_cell

    retest = ResultsFile.read(RETEST)
    ours = defaultdict(dict)
    for t in trials:
        if t["train_seed"] == 0 and t["block"] == "final" and t["row"] not in shared:
            ours[(t["row"], t["task"])][t["seed"]] = t["success"]
    lines = []
    for (row, task), mine in sorted(ours.items()):
        summary = retest.results.get(row, {}).get(task)
        path = retest.trials_path(summary) if summary else None
        if path is None:
            continue
        _, committed = read_cell(path)
        theirs = {r["seed"]: r["success"] for r in committed}
        same = sum(mine[s] == theirs[s] for s in mine if s in theirs)
        p = mcnemar_paired(theirs, mine)
        lines.append(f"| {LABELS.get(row, row)} | {TASK_COLUMNS[task]} | {sum(theirs.values())}/{len(theirs)} | "
                     f"{sum(mine.values())}/{len(mine)} | {same} of {len(mine)} | {p.b} : {p.c}, p = {p.pvalue:.2g} |")
    if not lines:
        return []
    return ["Training seed 0 retrained (no committed weights to evaluate on the confirmation block), beside the "
            "re-test's cell of the same seed, final block:", "",
            "| row | task | re-test | retrained | same outcome | only re-test : only retrained (McNemar) |",
            "| --- | --- | --- | --- | --- | --- |", *lines, ""]


def under_way(cells: Path) -> list[str]:
    """One line per training carried unfinished under the campaign's folder: its row, seed, task, stage and step."""
    from backend.campaigns import carried
    from fardp.eval.tables import LABELS, TASK_COLUMNS

    out = []
    for run in carried.folders(cells):
        m = carried.manifest_of(run)
        steps = ((m.get("config") or {}).get(m.get("stage") or "", {}).get("optim") or {}).get("steps")
        of = f" of {steps:,}" if steps else ""
        out.append(f"{LABELS.get(m['row'], m['row'])}, training seed {m['train_seed']}, "
                   f"{TASK_COLUMNS.get(m['task'], m['task'])}: {m.get('stage')} at step {m.get('step'):,}{of}")
    return out


def report(state: dict) -> str:
    spec = state["spec"]
    status = state["status"]
    done, total = _cells_in(status)
    out = [BEGIN, "",
           f"From `campaigns/replicates_v1.yaml` (frozen before its numbers; TOST margin "
           f"±{100 * spec.equivalence_margin:.0f} points): **{done} of {total} cells in** (a cell: one network on "
           f"one block, {spec.blocks['final'].trials} trials). Training seed 0 of FA-RDP (with HF alone and "
           f"HF-distilled alone) and ImplicitRDP is the re-test's committed network; per-trial JSONL under "
           f"`benchmarks/results/replicates_v1/`.", ""]
    missing = _missing(status)
    if missing:
        out += ["Cells not yet in:", "", *[f"- {m}" for m in missing], ""]
    if carried := under_way(state["cells"]):
        out += ["Trainings under way, carried unfinished from the last lab as files (`unfinished/`; the next lab "
                "goes on from them: [how](service/campaigns.md#a-training-that-outlasts-its-lab)):", "",
                *[f"- {c}" for c in carried], ""]
    for block in spec.blocks:
        first = spec.blocks[block].start
        out += [f"**{block.capitalize()} block ({first}–{first + spec.blocks[block].trials - 1})**", "",
                *network_table(state["trials"], block), ""]
    out += [*confirmation_latency_table(state["confirmation"]), ""]
    out += retrained_seed0(state["trials"], state["shared"])
    if missing:
        out += ["Verdicts: none yet. The spec decides each claim over all three networks of every row it names "
                "and both blocks; a verdict on part of them would be one the spec did not freeze.", ""]
    else:
        for v in state["verdicts"]:
            out += [f"Verdicts, {v['block']} block:", "", "```", v["text"], "```", ""]
        out += claims_table(state["retest_verdicts"], state["verdicts"])
    out.append(END)
    return "\n".join(out)


def committed_cells(block: str, cells: Path = CELLS) -> dict[tuple[str, str, int], Path]:
    """(task, row, training seed) -> the committed cell file of that network on ``block`` (the campaign's layout,
    ``<task>/<row>/train_seed_<k>/<block>.jsonl``)."""
    return {(p.parts[-4], p.parts[-3], int(p.parent.name.rsplit("_", 1)[1])): p
            for p in sorted(cells.glob(f"*/*/train_seed_*/{block}.jsonl"))}


def confirmation_trials(state: dict) -> dict[str, list[dict]]:
    """row -> the per-trial rows of every network's confirmation cell (all tasks) that the lab reports done, read
    from the committed JSONL the lab imported (the lab's export keeps no latency fields). The confirmation block,
    because every one of its cells was evaluated since the charged latency's mean and tail were recorded per
    trial; the final block's seed-0 cells are the re-test's, which kept the median only."""
    from fardp.eval.tables import all_rows
    from fardp.eval.trial_rows import read_cell

    done = {(c["task"], c["row"], c["train_seed"]) for c in state["status"]["cells"]
            if c["block"] == "confirmation" and c["state"] == "done"}
    rows: dict[str, list[dict]] = defaultdict(list)
    for (task, row, seed), path in committed_cells("confirmation", state.get("cells", CELLS)).items():
        if (task, row, seed) in done:
            rows[row] += read_cell(path)[1]
    return {r: rows[r] for r in all_rows() if r in rows}


def confirmation_latency_table(trials: dict[str, list[dict]]) -> list[str]:
    from fardp.eval.latency_stats import latency_table

    return latency_table(trials, "Charged latency on the confirmation block (latency profile; "
                         "each figure over the row's trials, every network and task it has")


def _word(v: dict) -> str:
    """A verdict's word as a table cell: with the margin where it says equivalent, with the n where undecided."""
    if v["verdict"] == "equivalent":
        return f"equivalent within ±{100 * v['margin']:.0f} points"
    n = v.get("n_needed_equivalence") if v.get("kind") == "equivalent" else v.get("n_needed")
    if v["verdict"] == "undecided" and n:
        return f"undecided (~{n} trials per cell to decide)"
    return v["verdict"]


def _interval(v: dict, mark_trials: bool = True) -> str:
    """The difference A - B in points with its interval: over training seeds (the bootstrap of networks, then
    trials, about its own estimate) where the claim has replicates, else the pooled difference and its trials'
    interval, marked "(trials)"; none for the lane and sigma claims."""
    if v.get("seed_ci") is not None:
        (lo, hi), d, mark = v["seed_ci"], v["seed_difference"], ""
    elif v.get("difference") is not None:
        (lo, hi), d, mark = v["ci"], v["difference"], " (trials)" if mark_trials else ""
    else:
        return "–"
    return f"{100 * d:+.1f} [{100 * lo:+.1f}, {100 * hi:+.1f}]{mark}"


def claims_table(retest: dict, blocks: list[dict]) -> list[str]:
    """Each claim the replicates decide: its verdict on each block with the difference and its interval over
    training seeds, beside the re-test's verdict on it (one network per cell, final block), saying plainly where
    the word changed: a claim that no longer holds reads as such, not as a footnote."""
    before = {v["claim"]: v["verdict"] for v in retest["verdicts"]}
    after = {b["block"]: {v["claim"]: v for v in b["verdicts"]} for b in blocks}
    names = list(after)
    claims = [c for c in after[names[0]] if any(after[b][c]["verdict"] != "no data" for b in names)]
    if not claims:
        return []
    lines = ["Each claim over three networks per cell, beside the re-test's single-network verdict (final block); "
             "difference A − B in points [95% interval over training seeds]:", "",
             "| claim | re-test: one network, final block | " + " | ".join(
                 f"three networks, {b} block | difference, {b}" for b in names) + " | changed |",
             "| --- | --- | " + " | ".join("--- | ---" for _ in names) + " | --- |"]
    for c in claims:
        was = before.get(c, "no data")
        cols = " | ".join(f"{_word(after[b][c])} | {_interval(after[b][c])}" for b in names)
        changed = [f"{b}: {was} → {after[b][c]['verdict']}" for b in names if after[b][c]["verdict"] != was]
        lines.append(f"| {c} | {was} | {cols} | {'; '.join(changed) or 'no'} |")
    return lines + [""]


# the speed claim's three statistics: (how a table names it, how the README does, the statistic over trials, field)
SPEED_FIGURES = (("the median of the trials' median steps", "median", "median", "latency_charged_median_ms"),
                 ("the mean of their mean steps", "mean", "mean", "latency_charged_mean_ms"),
                 ("the median of their 90th-percentile steps", "median p90", "median", "latency_charged_p90_ms"))


def _speed_parts(trials: dict[str, list[dict]], a: str, b: str, short: bool) -> list[str]:
    from fardp.eval.latency_stats import compare_latency

    parts = []
    for name, brief, statistic, field in SPEED_FIGURES:
        c = compare_latency(trials.get(a, []), trials.get(b, []), statistic, field)
        name = brief if short else name
        if not c.ratio:
            parts.append(f"{name}: unavailable")
        else:
            parts.append(f"{name} {c.a:.1f} {'vs' if short else 'against'} {c.b:.1f} ms (" +
                         (f"{1 / c.ratio:.1f}× less)" if c.ratio <= 1 else f"{c.ratio:.1f}× more)"))
    return parts


def speed_line(trials: dict[str, list[dict]], a: str = "fardp", b: str = "implicit_rdp") -> str:
    """The speed claim in the three statistics a reader may mean, each named (confirmation block, every network)."""
    from fardp.eval.tables import LABELS

    return (f"Speed ({LABELS[a]} against {LABELS[b]}, charged step on the confirmation block, every network): by "
            + "; by ".join(_speed_parts(trials, a, b, short=False)) + ".")


def claims_block(state: dict) -> str:
    """docs/results.md's summary: until every cell is in, how many are; then each claim's verdict word, its
    interval over training seeds and what changed since the re-test, and the speed claim with its statistic."""
    status = state["status"]
    done, total = _cells_in(status)
    out = [CLAIMS_BEGIN, ""]
    if _missing(status):
        out += [f"**{done} of {total} cells in**; no verdict until every cell is in "
                "([replicates.md](replicates.md): the cells so far and what they say about training noise).", ""]
    else:
        out += claims_table(state["retest_verdicts"], state["verdicts"])
        out += [speed_line(state["confirmation"]), ""]
    out.append(CLAIMS_END)
    return "\n".join(out)


README_WORDS = ("supported", "equivalent", "contradicted", "undecided")  # the order the README lists them in


def _readme_word(v: dict) -> str:
    return f"Equivalent within ±{100 * v['margin']:.0f} points" if v["verdict"] == "equivalent" else \
        v["verdict"].capitalize()


def _listed(items: list[tuple[dict, str]], none_contradicted: bool = False) -> str:
    """'Supported: a, b. Undecided: c.': each (verdict, text) under its verdict's word, words in README_WORDS'
    order; then "No claim contradicted." if asked (said once, after the last list, of every claim)."""
    out = []
    for word in README_WORDS:
        mine = [text for v, text in items if v["verdict"] == word]
        if mine:
            out.append(f"{_readme_word(next(v for v, _ in items if v['verdict'] == word))}: {', '.join(mine)}.")
    return " ".join(out + ["No claim contradicted."] * none_contradicted)


def _named(v: dict, numbers: str) -> str:
    """A claim as the README names it, with its numbers; a "greater" claim found equivalent reads "A ≈ B" (it is
    listed under "Equivalent within ±M points": neither is better by M)."""
    from fardp.eval.verdicts import CLAIMS

    short = next((c.short for c in CLAIMS if c.name == v["claim"]), "") or v["claim"]
    if v["verdict"] == "equivalent":
        short = short.replace(" > ", " ≈ ")
    return f"{short} ({numbers})" if numbers else short


def _replicate_items(blocks: list[dict], retest: dict[str, str], decided: list[str]) -> tuple[list, dict]:
    """The README's items for the claims the replicates decide, each with its interval over training seeds on each
    block that has data (a claim whose blocks disagree, or that one block alone decides, is an item per block, the
    block named), and what changed since the single-network re-test: the re-test's word -> the claims whose word
    moved from it."""
    items, changed = [], defaultdict(list)
    for claim in decided:
        per = {b["block"]: v for b in blocks for v in b["verdicts"] if v["claim"] == claim and v["verdict"] != "no data"}
        if len(per) == len(blocks) and len({v["verdict"] for v in per.values()}) == 1:
            v = next(iter(per.values()))
            items.append((v, _named(v, "; ".join(x for x in map(_interval, per.values()) if x != "–"))))
        else:
            items += [(v, _named(v, b + ("" if _interval(v) == "–" else f" {_interval(v)}"))) for b, v in per.items()]
        was = retest.get(claim, "no data")
        if any(v["verdict"] != was for v in per.values()):  # where it is now, its items say
            changed[was].append(_named({"claim": claim, "verdict": was}, ""))
    return items, changed


def readme_block(state: dict) -> str:
    """The README's claims: each of the paper's claims under its verdict word with its difference and interval.
    Once every cell is in, the claims the replicates decide by their verdicts on each block, what changed since
    the single-network re-test, and the speed by three named statistics; the other claims, and every claim
    before, by the re-test's verdicts. "No claim contradicted." once, after the last list, where none is."""
    from fardp.eval.verdicts import CLAIMS

    spec = state["spec"]
    trials = " and ".join(sorted({f"{b.trials}" for b in spec.blocks.values()}))
    paper = [c.name for c in CLAIMS]
    retest = [v for v in state["retest_verdicts"]["verdicts"] if v["claim"] in paper and v["verdict"] != "no data"]
    status = state["status"]
    speed = ", ".join(_speed_parts(state["confirmation"], "fardp", "implicit_rdp", short=True))
    complete = not _missing(status)
    judged = {v["claim"] for b in state["verdicts"] for v in b["verdicts"] if v["verdict"] != "no data"}
    decided = [c for c in paper if complete and c in judged]
    items, changed = _replicate_items(state["verdicts"], {v["claim"]: v["verdict"] for v in retest}, decided)
    rest = [(v, _named(v, "" if _interval(v) == "–" else _interval(v, mark_trials=False)))
            for v in retest if v["claim"] not in decided]
    none = not any(v["verdict"] == "contradicted" for v, _ in items + rest)
    out = []
    if complete:
        out.append(f"{len(spec.train_seeds)} networks per cell, one frozen spec ([replicates](docs/replicates.md)), "
                   f"{trials} trials each on the {' and the '.join(spec.blocks)} block; the word by the paired "
                   "test over task × training seed, A − B in points [95% interval over training seeds], "
                   f"{'; '.join(b['block'] for b in state['verdicts'])}. " + _listed(items, none and not rest)
                   + " Changed since one network per cell: " + ("; ".join(f"was {w}: {', '.join(c)}" for w, c in
                                                                       changed.items()) or "none") + ". Speed, FA-RDP's "
                   f"charged step vs ImplicitRDP's (confirmation block, all networks): {speed}.")
    if rest:
        out.append(("The rest, one network per cell (final block; interval over trials): " if complete else
                    f"One network per cell, {spec.blocks['final'].trials} trials on the final block; difference A − B "
                    "in points [95% interval over trials]. ") + _listed(rest, none))
    if not complete:
        done, total = _cells_in(status)
        out.append(f"{len(spec.train_seeds)} networks per cell on two seed blocks: **{done} of "
                   f"{total} cells in** ([replicates](docs/replicates.md)); no verdict until every "
                   "cell is in. Speed, FA-RDP's charged step vs ImplicitRDP's (confirmation block, the networks in so "
                   f"far): {speed}.")
    # wrapped as the README's prose is (a link or a number is never broken)
    wrap = lambda text: textwrap.fill(text, 110, break_long_words=False, break_on_hyphens=False)  # noqa: E731
    return "\n".join([README_BEGIN, *map(wrap, out), README_END])


def blocks(state: dict) -> dict[tuple[str, str], str]:
    """(begin, end) -> the block the committed files give, for each page a block of this report may be on."""
    return {(BEGIN, END): report(state), (CLAIMS_BEGIN, CLAIMS_END): claims_block(state),
            (README_BEGIN, README_END): readme_block(state)}


def write_block(doc: Path, made: dict[tuple[str, str], str]) -> None:
    """Replace, in ``doc``, each of the report's blocks the page holds (it must hold one)."""
    text = doc.read_text()
    held = [k for k in made if k[0] in text]
    if not held:
        raise SystemExit(f"{doc} holds none of the report's blocks (add its marker lines where it goes)")
    for begin, end in held:
        text = doc_block.replace(text, made[(begin, end)], begin, end)
    doc.write_text(text)


def current_block(doc: Path, begin: str = BEGIN, end: str = END) -> str:
    return doc_block.current(doc.read_text(), begin, end)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--write", type=Path, nargs="+", metavar="DOC",
                   help="replace the report's blocks in these Markdown files (docs/replicates.md docs/results.md)")
    p.add_argument("--check", type=Path, nargs="+", metavar="DOC",
                   help="exit 1 when a block of these Markdown files is not what the files give")
    args = p.parse_args(argv)
    made = blocks(campaign_state())
    for doc in args.write or []:
        write_block(doc, made)
    stale = []
    for doc in args.check or []:
        text = doc.read_text()
        held = [(b, e) for b, e in made if b in text]
        if not held:
            raise SystemExit(f"{doc} holds none of the report's blocks")
        stale += [str(doc)] if any(doc_block.current(text, b, e) != made[(b, e)] for b, e in held) else []
    if stale:
        print(f"stale: {', '.join(stale)} (python benchmarks/replicates_report.py --write {' '.join(stale)})",
              file=sys.stderr)
        return 1
    if not args.write and not args.check:
        print(made[(BEGIN, END)])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
