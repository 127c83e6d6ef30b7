"""The replicate campaign's training-seed-0 cells on the final block, for the rows whose seed-0 network is the
re-test's committed one (FA-RDP, HF alone, HF-distilled alone, ImplicitRDP): the re-test's trials
(``benchmarks/results/retest_v4.json``), written in the campaign's layout
(``benchmarks/results/replicates_v1/<task>/<row>/train_seed_0/final.jsonl``) so that the campaign's folder holds
every one of its cells and every trial line names its row and training seed, as the lab's own cells do.

Nothing is re-run or changed: each line is the re-test's line with ``row`` and ``train_seed`` added, the header the
re-test's with the campaign, row, training seed and the file it was taken from (``from``).

    python benchmarks/seed0_cells.py --write    # (re)write them
    python benchmarks/seed0_cells.py --check    # fail if any differs from the re-test's trials (tests run this)
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.replicates_report import CELLS, REPO, RETEST, SPEC, shared_with_retest  # noqa: E402


def seed0_cells(spec_path: Path = SPEC, retest: Path = RETEST, cells: Path = CELLS) -> dict[Path, tuple[dict, list]]:
    """destination -> (header, lines) of each seed-0 final cell the campaign takes from the re-test."""
    from fardp.campaign.spec import load_spec
    from fardp.eval.results_file import ResultsFile
    from fardp.eval.trial_rows import read_cell

    spec = load_spec(spec_path)
    results = ResultsFile.read(retest)
    out = {}
    for row in shared_with_retest(spec):
        for task in spec.tasks:
            source = results.trials_path(results.results[row][task])
            header, lines = read_cell(source)
            dest = cells / task / row / "train_seed_0" / "final.jsonl"
            out[dest] = ({**header, "row": row, "train_seed": 0, "campaign": spec.name,
                          "from": source.resolve().relative_to(REPO).as_posix()},
                         [{**line, "row": row, "train_seed": 0} for line in lines])
    return out


def main(argv: list[str] | None = None) -> int:
    from fardp.eval.trial_rows import read_cell, write_cell

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter)
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--write", action="store_true", help="write the cells")
    what.add_argument("--check", action="store_true", help="exit 1 if a written cell differs from the re-test's")
    args = p.parse_args(argv)
    wrong = []
    for dest, (header, lines) in seed0_cells().items():
        if args.write:
            write_cell(dest, header, lines)
            print(dest.relative_to(REPO))
        elif not dest.is_file() or json.dumps(read_cell(dest), sort_keys=True) != json.dumps((header, lines),
                                                                                             sort_keys=True):
            wrong.append(dest.relative_to(REPO).as_posix())
    if wrong:
        print("not the re-test's trials (run with --write): " + ", ".join(wrong), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
